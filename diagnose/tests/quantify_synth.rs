//! Measurements from ground-truth instance masks and ground-truth depth of the
//! synthetic bridge, against `gt/defects.json`: crack length and width, spall
//! depth, and the component each defect is placed on.

mod common;

use twinvault_diagnose::DefectClass;
use twinvault_diagnose::quantify::{DefectMeasurement, Frame, quantify_instances};

/// Each GT defect's best view at `month`: whole in the frame, most pixels.
fn best_views(month: u32) -> Vec<(u16, DefectMeasurement)> {
    let truth = common::truth(month);
    let boxes = common::bridge_components();
    let class = |id: u32| {
        truth
            .defects
            .iter()
            .find(|d| u32::from(d.id) == id)
            .map(|d| common::class_of(d.class))
    };
    // An exposed bar belongs to the spall on its component.
    let parent = |id: u32| {
        let d = truth.defects.iter().find(|d| u32::from(d.id) == id)?;
        (common::class_of(d.class) == DefectClass::ExposedRebar).then_some(())?;
        truth
            .defects
            .iter()
            .find(|s| {
                common::class_of(s.class) == DefectClass::Spalling && s.component == d.component
            })
            .map(|s| u32::from(s.id))
    };
    let mut best: Vec<(u16, DefectMeasurement)> = Vec::new();
    for f in common::frames(month) {
        let frame = Frame {
            camera: &f.camera,
            map: &f.map,
            image: Some(&f.image),
        };
        for m in quantify_instances(&f.instances, &class, &parent, frame, boxes.as_slice()) {
            let id = m.instance as u16;
            let rank = |m: &DefectMeasurement| (!m.touches_border, m.pixels);
            match best.iter_mut().find(|(i, _)| *i == id) {
                Some(b) if rank(&m) > rank(&b.1) => b.1 = m,
                Some(_) => {}
                None => best.push((id, m)),
            }
        }
    }
    best
}

#[test]
fn synthetic_defects_measure_close_to_their_ground_truth() {
    let mut worst_len_pct: f64 = 0.0;
    let mut worst_width_mm: f64 = 0.0;
    let mut worst_mean_width_mm: f64 = 0.0;
    let mut worst_depth_mm: f64 = 0.0;
    let (mut cracks, mut spalls) = (0, 0);
    for month in common::MONTHS {
        let truth = common::truth(month);
        let best = best_views(month);
        for gt in &truth.defects {
            let Some((_, m)) = best.iter().find(|(i, _)| *i == gt.id) else {
                panic!("month {month}: defect {} seen in no frame", gt.id);
            };
            assert_eq!(
                m.component.as_deref(),
                Some(gt.component.as_str()),
                "defect {}",
                gt.id
            );
            println!(
                "month {month:2} id {} {:?}: length {:.1} (gt {:.1}) mm, max width {:.2} (gt {:.2}) mm, mean width {:.2} (gt {:.2}), depth {:.1} (gt {:.1}) mm, area {:.4} (gt {:.4}) m², volume {:.2e} m³, {} px{} [mask widths {:.2}/{:.2}]",
                gt.id,
                m.class,
                m.length_mm,
                gt.length_mm,
                m.max_width_mm,
                gt.max_width_mm,
                m.mean_width_mm,
                gt.mean_width_mm,
                m.depth_mm,
                gt.depth_mm,
                m.area_m2,
                gt.area_m2,
                m.volume_m3,
                m.pixels,
                if m.touches_border {
                    " (cut by the frame)"
                } else {
                    ""
                },
                m.mask_max_width_mm,
                m.mask_mean_width_mm
            );
            match m.class {
                DefectClass::Crack if !m.touches_border => {
                    cracks += 1;
                    worst_len_pct = worst_len_pct
                        .max((m.length_mm - gt.length_mm).abs() / gt.length_mm * 100.0);
                    worst_width_mm = worst_width_mm.max((m.max_width_mm - gt.max_width_mm).abs());
                    worst_mean_width_mm =
                        worst_mean_width_mm.max((m.mean_width_mm - gt.mean_width_mm).abs());
                }
                DefectClass::Spalling => {
                    spalls += 1;
                    worst_depth_mm = worst_depth_mm.max((m.depth_mm - gt.depth_mm).abs());
                }
                _ => {}
            }
        }
    }
    println!(
        "worst over {cracks} whole cracks: length error {worst_len_pct:.2} %, max width error {worst_width_mm:.2} mm, mean width error {worst_mean_width_mm:.2} mm; worst over {spalls} spalls: depth error {worst_depth_mm:.2} mm"
    );
    assert!(cracks >= 6 && spalls >= 2, "too few defects seen whole");
    // Bounds a little above what this build measures (2.3 %, 0.17 mm, 0.07 mm, 0.02 mm).
    assert!(worst_len_pct <= 4.0, "length error {worst_len_pct:.2} %");
    assert!(
        worst_width_mm <= 0.25,
        "max width error {worst_width_mm:.2} mm"
    );
    assert!(
        worst_mean_width_mm <= 0.1,
        "mean width error {worst_mean_width_mm:.2} mm"
    );
    assert!(worst_depth_mm <= 1.0, "depth error {worst_depth_mm:.2} mm");
}
