//! report.html renders in a real headless Chromium (Debian's package,
//! installed by `scripts/render_report.sh` when absent) with every figure
//! visible: the screenshot has one plotted area per figure.

mod common;

use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;

/// Renders `html` with the repository's script; the screenshot's pixels
/// (RGB), width and height.
fn render(html: &Path, png_path: &Path) -> (Vec<u8>, usize, usize) {
    let o = Command::new("scripts/render_report.sh")
        .arg(html)
        .arg(png_path)
        .output()
        .expect("scripts/render_report.sh runs");
    assert!(
        o.status.success(),
        "rendering failed (Chromium could not be installed or run): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let file = std::io::BufReader::new(std::fs::File::open(png_path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        c => panic!("unexpected colour type {c:?}"),
    };
    let (w, h) = (info.width as usize, info.height as usize);
    let rgb = buf[..info.line_size * h]
        .chunks(info.line_size)
        .flat_map(|line| line.chunks(channels).flat_map(|p| [p[0], p[1], p[2]]))
        .collect();
    (rgb, w, h)
}

/// Vertical bands of the page where a chart's fine grid (plotters' light
/// mesh, RGB 241) fills many pixels of a row: one band per rendered figure
/// (bands shorter than 150 px are not a chart).
fn plotted_bands(rgb: &[u8], w: usize, h: usize) -> usize {
    let grid = |y: usize| {
        (0..w)
            .filter(|&x| {
                let p = &rgb[3 * (y * w + x)..3 * (y * w + x) + 3];
                p == [241, 241, 241]
            })
            .count()
            > 100
    };
    let (mut bands, mut start, mut last) = (0, None::<usize>, 0);
    for y in 0..h {
        if grid(y) {
            if start.is_none() {
                start = Some(y);
            }
            last = y;
        } else if let Some(s) = start {
            if y - last > 20 {
                if last - s >= 150 {
                    bands += 1;
                }
                start = None;
            }
        }
    }
    if let Some(s) = start {
        if last - s >= 150 {
            bands += 1;
        }
    }
    bands
}

fn figures_in(html: &str) -> usize {
    html.matches("<figure id=").count()
}

fn check(html: &Path, png: &Path) {
    let text = std::fs::read_to_string(html).unwrap();
    // One file: nothing is fetched.
    assert!(!text.contains("src=\"http") && !text.contains("href=\"http"));
    let figures = figures_in(&text);
    assert!(figures >= 10, "{figures} figures inline");
    assert_eq!(
        text.matches("<svg").count(),
        figures,
        "every figure is inline SVG"
    );
    let (rgb, w, h) = render(html, png);
    let bands = plotted_bands(&rgb, w, h);
    assert_eq!(
        bands,
        figures,
        "{}: {bands} figures visible of {figures}",
        html.display()
    );
}

/// A fresh scratch directory, removed when the guard drops (also when the
/// test fails).
fn tmp(name: &str) -> tempfile::TempDir {
    common::scratch(&format!("slewgear_html_{name}_"))
}

#[test]
fn a_fresh_report_renders_with_every_figure() {
    let dir_guard = tmp("fresh");
    let dir = dir_guard.path();
    let mut p: Value =
        serde_json::from_str(&std::fs::read_to_string("problems/one_beam.json").unwrap()).unwrap();
    p["slew"]["duration_s"] = json!(2.0);
    p["slew"]["required_time_s"] = json!(1.5);
    p["name"] = json!("quick_html");
    let prob = dir.join("quick_html.json");
    std::fs::write(&prob, serde_json::to_string(&p).unwrap()).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_slewgear"))
        .args([
            "design",
            prob.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(
        matches!(o.status.code(), Some(0) | Some(4)),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    check(&out.join("report.html"), &dir.join("report.png"));
}

#[test]
fn the_committed_one_beam_report_renders_with_every_figure() {
    let dir_guard = tmp("committed");
    let dir = dir_guard.path();
    check(
        Path::new("results/one_beam/report.html"),
        &dir.join("report.png"),
    );
}
