//! Pitch-curve export: CSV tables (θ, r, x, y in each gear's body frame),
//! DXF drawings of each cam for CAD (through the `dxf` crate) and SVG
//! pictures (the pair in mesh at positions along the slew; n(θ)).

use super::SlewGear;
use crate::fsutil::write_atomic;
use crate::plot::{equal_aspect_svg, line_chart_svg, Series, Stroke};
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

/// A cam's point at law parameter `s` in its body frame as drawn for CAD:
/// (polar angle φ, r, x, y), x = r cos φ, y = r sin φ, both cams seen from
/// the same side, so that they mesh as drawn by rotations alone: the
/// driving cam with its pivot at the origin turned by −θ1*, the driven one
/// with its pivot at (C, 0) turned by π + θ2* (at the slew's start, θ* = 0,
/// the driven drawing is turned half a revolution and the contact point is
/// (r1, 0)). The two cams of an external pair turn in opposite senses, so
/// where the driving body angle is θ1 the driven one is −θ2 ([`mesh_view`]
/// places it at π − (θ2 − θ2*), a reflection of θ2's sense); drawn with +θ2,
/// the driven cam was the mirror image of the one that rolls on the
/// driving cam. A negative slew uses the mirrored pair (MODEL.md §1): both
/// angles change sign.
pub fn body_point(g: &SlewGear, s: f64, driving: bool) -> (f64, f64, f64, f64) {
    let sense = g.direction();
    let p = g.pair.point(s);
    let (phi, r) = if driving {
        (sense * p.theta1, p.r1)
    } else {
        (-sense * p.theta2, p.r2)
    };
    let (sn, cs) = phi.sin_cos();
    (phi, r, r * cs, r * sn)
}

/// CSV text of both pitch curves, one row per sample of the design range:
/// the body-frame polar angle and radius and x, y ([`body_point`]).
pub fn curves_csv(g: &SlewGear) -> (String, String) {
    let mut drv = String::from("theta1_rad,r1_m,x_m,y_m\n");
    let mut dvn = String::from("theta2_rad,r2_m,x_m,y_m\n");
    for s in samples(g) {
        for (csv, driving) in [(&mut drv, true), (&mut dvn, false)] {
            let (phi, r, x, y) = body_point(g, s, driving);
            csv.push_str(&format!("{phi:.12e},{r:.12e},{x:.12e},{y:.12e}\n"));
        }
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
        let (phi, _, x, y) = body_point(g, s, driving);
        (phi, x * MM, y * MM)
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
    // $MEASUREMENT: metric (the crate's default is English, which a CAD
    // tool reads as inches for hatch patterns and line types).
    drawing.header.drawing_units = dxf::enums::DrawingUnits::Metric;
    // The drawing's extents ($EXTMIN, $EXTMAX: a CAD tool's "zoom to
    // extents" reads them; the crate writes 0, 0): the outline, the slew's
    // range and the pivot's 1 mm circle.
    let (lo, hi) = outline
        .vertices
        .iter()
        .chain(&used.vertices)
        .map(|v| (v.x, v.y))
        .chain([(-1.0, -1.0), (1.0, 1.0)])
        .fold(
            (
                (f64::INFINITY, f64::INFINITY),
                (f64::NEG_INFINITY, f64::NEG_INFINITY),
            ),
            |(lo, hi), (x, y)| ((lo.0.min(x), lo.1.min(y)), (hi.0.max(x), hi.1.max(y))),
        );
    drawing.header.minimum_drawing_extents = dxf::Point::new(lo.0, lo.1, 0.0);
    drawing.header.maximum_drawing_extents = dxf::Point::new(hi.0, hi.1, 0.0);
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

/// Hub radius as a fraction of its cam's minimum pitch radius: a boss
/// around the shaft that stays well inside the pitch curve everywhere. Each
/// cam gets its own (the two may differ by orders of magnitude, as in
/// `gear_example`, where one shared radius would vanish on the large cam).
const HUB_FRACTION: f64 = 0.25;

/// Gear `cam` of the pair: 0 the driving one, 1 the driven.
type Cam = usize;

/// One mesh position of the pair in world coordinates, O1 at (dx, 0) and
/// O2 at (dx + C, 0), the contact point on O1O2.
///
/// The bands (MODEL.md §1: "convex cams wrapped by thin bands", no
/// backlash). A band is inextensible and the curves roll without slip, so
/// the band on one cam from its anchor to the contact point plus the band
/// on the other cam from the contact point to its anchor must keep their
/// length. As θ grows the contact point moves along both curves towards
/// their high end (body angle θ1 on the driving cam, θ2 on the driven), so
/// a band that lengthens on one cam must shorten on the other: every band
/// is anchored at the low end of one cam and the high end of the other.
/// Without backlash the pair needs one band per direction of torque, which
/// makes a crossed pair (they cross at the contact point):
/// * band 0, anchored at the driving cam's low end (θ1 at −m) and the driven
///   cam's high end (θ2 at span + m): turning the driving cam to increase
///   θ1 winds it onto the driving cam and off the driven one — it is the
///   band in tension that drives θ1↑;
/// * band 1, the driving cam's high end and the driven cam's low end: the
///   band that drives θ1↓.
///
/// The anchors sit at the ends of the design range, the ends of the plate
/// the cam is cut to ([`cam_dxf`]).
#[derive(Clone, Debug)]
pub struct MeshView {
    /// The law's parameter (driven progress θ) at this position.
    pub theta: f64,
    pub pivots: [(f64, f64); 2],
    pub contact: (f64, f64),
    /// Per cam, the pitch curve the slew sweeps, θ ∈ [0, span].
    pub used: [Vec<(f64, f64)>; 2],
    /// Per cam, the design margins [−m, 0] and [span, span + m] (a single
    /// point each when m = 0).
    pub margins: [[Vec<(f64, f64)>; 2]; 2],
    /// `bands[b][cam]`: band b on a cam, from its anchor to the contact
    /// point (the last point).
    pub bands: [[Vec<(f64, f64)>; 2]; 2],
    /// Per cam, the hub: a closed circle about the pivot.
    pub hubs: [Vec<(f64, f64)>; 2],
    pub hub_radius: [f64; 2],
}

/// The pair at driven progress `theta` (see [`MeshView`]), drawn `dx` to
/// the right.
pub fn mesh_view(g: &SlewGear, theta: f64, dx: f64) -> MeshView {
    let c = g.pair.c;
    let (lo, hi) = (-g.margin, g.span() + g.margin);
    let at = g.pair.point(theta);
    // Body point at parameter s of a cam, in the world: the driving body
    // angle φ1 sits at φ1 − θ1*, the driven φ2 (turning the other way) at
    // π − (φ2 − θ2*), so the contact is on O1O2.
    // A negative slew's pair is the mirror image (MODEL.md §1, as the
    // exported drawings: [`body_point`]).
    let sense = g.direction();
    let world = |cam: Cam, s: f64| {
        let p = g.pair.point(s);
        if cam == 0 {
            let a = p.theta1 - at.theta1;
            (dx + p.r1 * a.cos(), sense * p.r1 * a.sin())
        } else {
            let a = std::f64::consts::PI - (p.theta2 - at.theta2);
            (dx + c + p.r2 * a.cos(), sense * p.r2 * a.sin())
        }
    };
    // The curve from parameter `from` to `to`, both ends exact, as densely
    // sampled as the export.
    let arc = |cam: Cam, from: f64, to: f64| -> Vec<(f64, f64)> {
        let n = (((SAMPLES - 1) as f64 * (to - from).abs() / (hi - lo)).ceil() as usize).max(1);
        (0..=n)
            .map(|i| {
                let s = if i == n {
                    to
                } else {
                    from + (to - from) * i as f64 / n as f64
                };
                world(cam, s)
            })
            .collect()
    };
    let pivots = [(dx, 0.0), (dx + c, 0.0)];
    let r_min = |cam: Cam| {
        samples(g)
            .into_iter()
            .map(|s| {
                let p = g.pair.point(s);
                if cam == 0 {
                    p.r1
                } else {
                    p.r2
                }
            })
            .fold(f64::INFINITY, f64::min)
    };
    let hub_radius = [HUB_FRACTION * r_min(0), HUB_FRACTION * r_min(1)];
    let hub = |cam: Cam| -> Vec<(f64, f64)> {
        let (x, y) = pivots[cam];
        (0..=72)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 72.0;
                (x + hub_radius[cam] * a.cos(), y + hub_radius[cam] * a.sin())
            })
            .collect()
    };
    MeshView {
        theta,
        pivots,
        contact: (dx + at.r1, 0.0),
        used: [arc(0, 0.0, g.span()), arc(1, 0.0, g.span())],
        margins: [
            [arc(0, lo, 0.0), arc(0, g.span(), hi)],
            [arc(1, lo, 0.0), arc(1, g.span(), hi)],
        ],
        bands: [
            [arc(0, lo, theta), arc(1, hi, theta)],
            [arc(0, hi, theta), arc(1, lo, theta)],
        ],
        hubs: [hub(0), hub(1)],
        hub_radius,
    }
}

/// The pair drawn in mesh at `positions` (fractions of the slew), side by
/// side, as the cams a machinist cuts ([`mesh_view`]): each pitch curve
/// solid over the range the slew sweeps, thin and dashed over the design
/// margins; a hub at each pivot; both bands of the crossed pair as wide
/// translucent strokes from their anchors to the contact point; the line
/// of centres dashed grey, pivots and contact point as dots.
pub fn mesh_svg(g: &SlewGear, title: &str, positions: &[f64]) -> Result<String, String> {
    let c = g.pair.c;
    let rmax = samples(g)
        .into_iter()
        .map(|s| {
            let p = g.pair.point(s);
            p.r1.max(p.r2)
        })
        .fold(0.0, f64::max);
    let shift = c + 2.2 * rmax;
    const BANDS: [(&str, usize); 2] = [
        ("band (wrapped), drives θ1↑", 2),
        ("band (wrapped), drives θ1↓", 4),
    ];
    const CAMS: [&str; 2] = ["driving", "driven"];
    let mut strokes = Vec::new();
    let mut markers = Vec::new();
    for (k, &f) in positions.iter().enumerate() {
        let v = mesh_view(g, f * g.span(), k as f64 * shift);
        // Labels on the first position only: one legend entry each.
        let label = |w: &'static str| if k == 0 { w } else { "" };
        for (cam, name) in CAMS.iter().enumerate() {
            strokes.push(Stroke {
                width: 3,
                ..Stroke::line(label(name), v.used[cam].clone(), cam)
            });
        }
        // No margin (m = 0): nothing to tell apart from the used range.
        for cam in (0..2).filter(|_| g.margin > 0.0) {
            for side in 0..2 {
                strokes.push(Stroke {
                    width: 1,
                    dashed: true,
                    ..Stroke::line(
                        if cam == 0 && side == 0 {
                            label("margin (beyond the slew)")
                        } else {
                            ""
                        },
                        v.margins[cam][side].clone(),
                        cam,
                    )
                });
            }
        }
        for cam in 0..2 {
            strokes.push(Stroke {
                width: 1,
                opacity: 0.3,
                filled: true,
                ..Stroke::line(
                    if cam == 0 { label("hub") } else { "" },
                    v.hubs[cam].clone(),
                    5,
                )
            });
        }
        // Beneath the pitch curves, which stay visible on top of them.
        for (b, &(name, color)) in BANDS.iter().enumerate() {
            for cam in 0..2 {
                strokes.push(Stroke {
                    width: 9,
                    opacity: 0.35,
                    under: true,
                    ..Stroke::line(
                        if cam == 0 { label(name) } else { "" },
                        v.bands[b][cam].clone(),
                        color,
                    )
                });
            }
        }
        strokes.push(Stroke {
            width: 1,
            dashed: true,
            ..Stroke::line("", v.pivots.to_vec(), 5)
        });
        markers.extend(v.pivots);
        markers.push(v.contact);
    }
    let pos: Vec<String> = positions
        .iter()
        // The joint's angle there, θ0 + s·f·span.
        .map(|f| {
            format!(
                "{:.0}°",
                (g.start + g.direction() * (f * g.span())).to_degrees()
            )
        })
        .collect();
    equal_aspect_svg(
        &format!("{title} — in mesh at θ = {}", pos.join(", ")),
        &strokes,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gear::{GearLimits, Law};

    /// The one_beam design's pair: C = 0.1 m, 0 → 90°, margin 5°.
    fn pair() -> SlewGear {
        SlewGear::new(
            Law::Hyperbolic {
                c1: 1.2809,
                c2: 2.5095,
            },
            0.1,
            0.0,
            90f64.to_radians(),
            5f64.to_radians(),
            GearLimits::default(),
        )
    }

    fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
        (a.0 - b.0).hypot(a.1 - b.1)
    }

    fn length(p: &[(f64, f64)]) -> f64 {
        p.windows(2).map(|w| dist(w[0], w[1])).sum()
    }

    #[test]
    fn bands_run_from_their_anchors_to_the_contact_point() {
        let g = pair();
        for f in [0.0, 0.3, 1.0] {
            let v = mesh_view(&g, f * g.span(), 0.25);
            assert!(dist(v.contact, (0.25 + g.pair.point(f * g.span()).r1, 0.0)) < 1e-15);
            for b in 0..2 {
                for cam in 0..2 {
                    let end = *v.bands[b][cam].last().unwrap();
                    assert!(dist(end, v.contact) < 1e-9, "band {b} cam {cam}: {end:?}");
                }
            }
            // Anchors: band 0 at the driving cam's low end and the driven
            // cam's high end, band 1 the other way round.
            let [[lo1, hi1], [lo2, hi2]] = &v.margins;
            assert!(dist(v.bands[0][0][0], lo1[0]) < 1e-12);
            assert!(dist(v.bands[0][1][0], *hi2.last().unwrap()) < 1e-12);
            assert!(dist(v.bands[1][0][0], *hi1.last().unwrap()) < 1e-12);
            assert!(dist(v.bands[1][1][0], lo2[0]) < 1e-12);
            // The used range joins the margins.
            for cam in 0..2 {
                assert!(dist(*v.margins[cam][0].last().unwrap(), v.used[cam][0]) < 1e-12);
                assert!(dist(*v.used[cam].last().unwrap(), v.margins[cam][1][0]) < 1e-12);
            }
        }
    }

    #[test]
    fn each_band_keeps_its_length_while_the_pair_rolls() {
        // An inextensible band: what unwraps from one cam wraps onto the
        // other (this fails if both anchors were at the same end).
        let g = pair();
        let views: Vec<MeshView> = (0..=4)
            .map(|i| mesh_view(&g, g.span() * i as f64 / 4.0, 0.0))
            .collect();
        for b in 0..2 {
            let total: Vec<f64> = views
                .iter()
                .map(|v| length(&v.bands[b][0]) + length(&v.bands[b][1]))
                .collect();
            for t in &total {
                assert!((t / total[0] - 1.0).abs() < 1e-5, "band {b}: {total:?}");
            }
            // While the share on the driving cam changes by a lot.
            let on_driving = |v: &MeshView| length(&v.bands[b][0]);
            assert!((on_driving(&views[4]) - on_driving(&views[0])).abs() > 0.3 * total[0]);
        }
    }

    #[test]
    fn hubs_sit_at_the_pivots_inside_the_pitch_curves() {
        let g = pair();
        let v = mesh_view(&g, 0.5 * g.span(), 0.25);
        assert_eq!(v.pivots, [(0.25, 0.0), (0.35, 0.0)]);
        for cam in 0..2 {
            let r_min = v.used[cam]
                .iter()
                .chain(&v.margins[cam][0])
                .chain(&v.margins[cam][1])
                .map(|&p| dist(p, v.pivots[cam]))
                .fold(f64::INFINITY, f64::min);
            let rho = v.hub_radius[cam];
            assert!(
                rho > 0.1 * r_min && rho < 0.5 * r_min,
                "cam {cam}: {rho} vs {r_min}"
            );
            for &p in &v.hubs[cam] {
                assert!((dist(p, v.pivots[cam]) - rho).abs() < 1e-12);
            }
        }
    }
}
