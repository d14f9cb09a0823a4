//! Measurements from ground-truth instance masks and ground-truth depth of the
//! synthetic bridge, against `gt/defects.json`: crack length and width, spall
//! depth, and the component each defect is placed on.

mod common;

use twinvault_diagnose::synthetic::{best_views, measurement_errors};

#[test]
fn synthetic_defects_measure_close_to_their_ground_truth() {
    let epochs: Vec<_> = common::MONTHS.map(common::truth_epoch).to_vec();
    for (month, epoch) in common::MONTHS.iter().zip(&epochs) {
        for (gt, best) in best_views(epoch) {
            let Some(d) = best else {
                panic!("month {month}: defect {} seen in no frame", gt.id);
            };
            let m = &d.measurement;
            assert_eq!(
                m.component.as_deref(),
                Some(gt.component.as_str()),
                "defect {}",
                gt.id
            );
            println!(
                "month {month:2} id {} {:?}: length {:.1} (gt {:.1}) mm, max width {:.2} (gt {:.2}) mm, mean width {:.2} (gt {:.2}), depth {:.1} (gt {:.1}) mm, volume {:.2e} m³, {} px{}{} [mask widths {:.2}/{:.2}]",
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
                m.volume_m3,
                m.pixels,
                if d.closeup { " (close-up)" } else { "" },
                if m.touches_border {
                    " (cut by the frame)"
                } else {
                    ""
                },
                m.mask_max_width_mm,
                m.mask_mean_width_mm
            );
        }
    }
    let e = measurement_errors(&epochs);
    println!(
        "worst over {} whole cracks: length error {:.2} %, max width error {:.2} mm ({:.2} mm over {} on close-ups), mean width error {:.2} mm; worst over {} spalls: depth error {:.2} mm",
        e.cracks,
        e.crack_length_error_pct_max,
        e.crack_width_error_mm_max,
        e.crack_width_error_mm_max_closeups,
        e.closeup_cracks,
        e.crack_mean_width_error_mm_max,
        e.spalls,
        e.spall_depth_error_mm_max
    );
    assert!(e.missed.is_empty() && e.misplaced.is_empty(), "{e:?}");
    assert!(e.cracks >= 6 && e.spalls >= 2, "too few defects seen whole");
    assert!(
        e.closeup_cracks >= 3,
        "the close-ups are the cracks' best views"
    );
    // Bounds a little above what this build measures (2.3 %, 0.08 mm, 0.04 mm, 0.02 mm);
    // the width bound is the goal (0.1 mm on close-ups).
    assert!(e.crack_length_error_pct_max <= 4.0, "{e:?}");
    assert!(e.crack_width_error_mm_max <= 0.1, "{e:?}");
    assert!(e.crack_mean_width_error_mm_max <= 0.06, "{e:?}");
    assert!(e.spall_depth_error_mm_max <= 1.0, "{e:?}");
}
