//! Pitch-curve export: CSV tables (θ, r, x, y in each gear's body frame),
//! DXF drawings of each cam for CAD (through the `dxf` crate) and SVG
//! pictures (the pair in mesh at positions along the slew; n(θ)).

use super::SlewGear;
use crate::fsutil::write_atomic;
use crate::plot::{equal_aspect_svg, line_chart_svg, Series};
use std::path::Path;

/// Samples along the design range used for export.
const SAMPLES: usize = 721;

/// Parameter samples over the design range [−m, span + m].
fn samples(g: &SlewGear) -> Vec<f64> {
    let (lo, hi) = (-g.margin, g.span() + g.margin);
    (0..SAMPLES)
        .map(|i| lo + (hi - lo) * i as f64 / (SAMPLES - 1) as f64)
        .collect()
}

/// CSV text of both pitch curves: one row per sample.
pub fn curves_csv(g: &SlewGear) -> (String, String) {
    let mut drv = String::from("theta1_rad,r1_m,x_m,y_m\n");
    let mut dvn = String::from("theta2_rad,r2_m,x_m,y_m\n");
    for s in samples(g) {
        let p = g.pair.point(s);
        let (s1, c1) = p.theta1.sin_cos();
        let (s2, c2) = p.theta2.sin_cos();
        drv.push_str(&format!(
            "{:.12e},{:.12e},{:.12e},{:.12e}\n",
            p.theta1,
            p.r1,
            p.r1 * c1,
            p.r1 * s1
        ));
        dvn.push_str(&format!(
            "{:.12e},{:.12e},{:.12e},{:.12e}\n",
            p.theta2,
            p.r2,
            p.r2 * c2,
            p.r2 * s2
        ));
    }
    (drv, dvn)
}

/// Millimetres per metre (DXF drawings are in mm).
const MM: f64 = 1e3;

/// Layers of a cam's DXF drawing.
pub const LAYER_OUTLINE: &str = "CAM_OUTLINE";
pub const LAYER_PITCH: &str = "PITCH_SLEW_RANGE";
pub const LAYER_CENTRE: &str = "CENTRE";

/// The DXF drawing of one cam of the pair (the driving one, or the driven)
/// in its body frame, in mm, pivot at the origin: on `CAM_OUTLINE` the
/// closed outline a plate is cut to — the pitch curve over the design
/// range [−m, span + m] closed through the pivot (a full turn closes on
/// itself) — the same points as the CSV; on `PITCH_SLEW_RANGE` the open
/// pitch curve over the range the slew actually uses [0, span]; on
/// `CENTRE` the pivot (a 1 mm circle).
pub fn cam_dxf(g: &SlewGear, driving: bool) -> dxf::Drawing {
    use dxf::entities::{Circle, Entity, EntityType, LwPolyline};
    use dxf::LwPolylineVertex;
    let point = |s: f64| {
        let p = g.pair.point(s);
        let (th, r) = if driving {
            (p.theta1, p.r1)
        } else {
            (p.theta2, p.r2)
        };
        let (sn, cs) = th.sin_cos();
        (th, r * cs * MM, r * sn * MM)
    };
    let vertex = |(x, y): (f64, f64)| LwPolylineVertex {
        x,
        y,
        ..Default::default()
    };
    let ss = samples(g);
    let pts: Vec<(f64, f64, f64)> = ss.iter().map(|&s| point(s)).collect();
    let sweep = (pts[pts.len() - 1].0 - pts[0].0).abs();
    let mut outline = LwPolyline::default();
    let full_turn = sweep >= std::f64::consts::TAU;
    if !full_turn {
        outline.vertices.push(vertex((0.0, 0.0)));
    }
    outline
        .vertices
        .extend(pts.iter().map(|&(_, x, y)| vertex((x, y))));
    outline.set_is_closed(true);
    let mut used = LwPolyline::default();
    let n_used = 181;
    used.vertices.extend((0..n_used).map(|i| {
        let (_, x, y) = point(g.span() * i as f64 / (n_used - 1) as f64);
        vertex((x, y))
    }));
    let mut drawing = dxf::Drawing::new();
    // LWPOLYLINE needs R14 or later; R2000 is read by every CAD tool.
    drawing.header.version = dxf::enums::AcadVersion::R2000;
    drawing.header.default_drawing_units = dxf::enums::Units::Millimeters;
    for (layer, e) in [
        (LAYER_OUTLINE, EntityType::LwPolyline(outline)),
        (LAYER_PITCH, EntityType::LwPolyline(used)),
        (
            LAYER_CENTRE,
            EntityType::Circle(Circle {
                radius: 1.0,
                ..Default::default()
            }),
        ),
    ] {
        let mut entity = Entity::new(e);
        entity.common.layer = layer.into();
        drawing.add_entity(entity);
    }
    drawing
}

/// The header dates a drawing is written with: 2000-01-01 00:00 as a
/// Julian date. The dxf crate stamps the clock (and the local time zone)
/// there, and random GUIDs; a drawing of the same cam must be the same
/// bytes, every run.
const DXF_DATE: &str = "2451544.5";
const DXF_DATE_VARIABLES: [&str; 4] = ["$TDCREATE", "$TDUCREATE", "$TDUPDATE", "$TDUUPDATE"];
const DXF_GUID_VARIABLES: [&str; 2] = ["$FINGERPRINTGUID", "$VERSIONGUID"];

/// A drawing's DXF bytes (ASCII), its dates fixed to [`DXF_DATE`].
fn dxf_bytes(d: &dxf::Drawing) -> std::io::Result<Vec<u8>> {
    let mut buf = Vec::new();
    d.save(&mut buf)
        .map_err(|e| std::io::Error::other(format!("DXF: {e}")))?;
    let text = String::from_utf8(buf).map_err(std::io::Error::other)?;
    // Group pairs: a `9` code line, the variable's name, its value's code
    // line, the value.
    let mut lines: Vec<String> = text.split("\r\n").map(str::to_string).collect();
    let mut guids = Vec::new();
    for k in 0..lines.len().saturating_sub(2) {
        let name = lines[k].trim().to_string();
        let name = name.as_str();
        if DXF_DATE_VARIABLES.contains(&name) && lines[k + 1].trim() == "40" {
            lines[k + 2] = DXF_DATE.into();
        }
        if DXF_GUID_VARIABLES.contains(&name) && lines[k + 1].trim() == "2" {
            lines[k + 2].clear();
            guids.push(k + 2);
        }
    }
    // The GUIDs (random in the crate) become a hash of the drawing itself:
    // the same cam, the same GUID; another cam, another.
    let h = crate::design::run::fnv1a(lines.join("\r\n").as_bytes());
    for (i, &k) in guids.iter().enumerate() {
        let g = h ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let hi = crate::design::run::fnv1a(&g.to_le_bytes());
        lines[k] = format!(
            "{:08x}-{:04x}-{:04x}-{:04x}-{:012x}",
            g >> 32,
            (g >> 16) & 0xffff,
            g & 0xffff,
            hi >> 48,
            hi & 0xffff_ffff_ffff
        );
    }
    Ok(lines.join("\r\n").into_bytes())
}

/// Writes both pitch curves of `g` as CSV and DXF: `<prefix>pitch_driving`
/// and `<prefix>pitch_driven` `.csv` / `.dxf` in `dir`.
pub fn write_pitch_files(g: &SlewGear, dir: &Path, prefix: &str) -> std::io::Result<()> {
    let (a, b) = curves_csv(g);
    for (name, csv, driving) in [("driving", a, true), ("driven", b, false)] {
        write_atomic(
            &dir.join(format!("{prefix}pitch_{name}.csv")),
            csv.as_bytes(),
        )?;
        write_atomic(
            &dir.join(format!("{prefix}pitch_{name}.dxf")),
            &dxf_bytes(&cam_dxf(g, driving))?,
        )?;
    }
    Ok(())
}

/// The pair drawn in mesh at `positions` (fractions of the slew), side by
/// side: driving pivot O1 at the origin, driven pivot O2 at (C, 0); the
/// driving body point at angle φ1 sits at world angle φ1 − θ1*, the driven one
/// (turning the other way) at π − (φ2 − θ2*), so the contact is on O1O2.
pub fn mesh_svg(g: &SlewGear, title: &str, positions: &[f64]) -> Result<String, String> {
    let c = g.pair.c;
    let ss = samples(g);
    let pts: Vec<_> = ss.iter().map(|&s| g.pair.point(s)).collect();
    let rmax = pts.iter().map(|p| p.r1.max(p.r2)).fold(0.0, f64::max);
    let shift = c + 2.2 * rmax;
    let mut series = Vec::new();
    let mut markers = Vec::new();
    for (k, &f) in positions.iter().enumerate() {
        let at = g.pair.point(f * g.span());
        let dx = k as f64 * shift;
        let drv = pts
            .iter()
            .map(|p| {
                let a = p.theta1 - at.theta1;
                (dx + p.r1 * a.cos(), p.r1 * a.sin())
            })
            .collect();
        let dvn = pts
            .iter()
            .map(|p| {
                let a = std::f64::consts::PI - (p.theta2 - at.theta2);
                (dx + c + p.r2 * a.cos(), p.r2 * a.sin())
            })
            .collect();
        let label = |w: &str| {
            if k == 0 {
                w.to_string()
            } else {
                String::new()
            }
        };
        series.push(Series {
            label: label("driving"),
            points: drv,
            color: 0,
            dashed: false,
        });
        series.push(Series {
            label: label("driven"),
            points: dvn,
            color: 1,
            dashed: false,
        });
        series.push(Series {
            label: String::new(),
            points: vec![(dx, 0.0), (dx + c, 0.0)],
            color: 5,
            dashed: true,
        });
        markers.push((dx, 0.0));
        markers.push((dx + c, 0.0));
        markers.push((dx + at.r1, 0.0));
    }
    let pos: Vec<String> = positions
        .iter()
        .map(|f| format!("{:.0}°", (f * g.span()).to_degrees()))
        .collect();
    equal_aspect_svg(
        &format!("{title} — in mesh at θ = {}", pos.join(", ")),
        &series,
        &markers,
    )
}

/// n(θ) of the pair over the design range.
pub fn ratio_svg(g: &SlewGear, title: &str) -> Result<String, String> {
    let pts = samples(g)
        .into_iter()
        .map(|s| (s.to_degrees(), g.pair.point(s).n))
        .collect();
    line_chart_svg(
        title,
        "driven angle θ (deg)",
        "speed ratio n = dθ2/dθ1",
        &[Series {
            label: String::new(),
            points: pts,
            color: 0,
            dashed: false,
        }],
    )
}

/// Writes `pitch_driving.csv`, `pitch_driven.csv`, `pitch_mesh.svg` and
/// `ratio.svg` into `dir`; `prefix` is prepended to each name.
pub fn write_gear_files(
    g: &SlewGear,
    dir: &Path,
    prefix: &str,
    title: &str,
) -> std::io::Result<()> {
    write_pitch_files(g, dir, prefix)?;
    let io = |e: String| std::io::Error::other(e);
    let mesh = mesh_svg(g, title, &[0.0, 0.5, 1.0]).map_err(io)?;
    write_atomic(
        &dir.join(format!("{prefix}pitch_mesh.svg")),
        mesh.as_bytes(),
    )?;
    let ratio = ratio_svg(g, &format!("{title} — speed ratio")).map_err(io)?;
    write_atomic(&dir.join(format!("{prefix}ratio.svg")), ratio.as_bytes())
}
