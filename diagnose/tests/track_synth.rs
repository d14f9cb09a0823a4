//! Tracks over the synthetic bridge's four epochs (months 0, 3, 6, 12), from
//! every frame's ground-truth instances and depth: each track must be exactly
//! one ground-truth defect, each defect one track, with the state its ground
//! truth implies.

mod common;

use twinvault_diagnose::synthetic::track_score;

#[test]
fn synthetic_defects_form_one_track_each_with_the_right_state() {
    let epochs: Vec<_> = common::MONTHS.map(common::truth_epoch).to_vec();
    let score = track_score(&epochs);
    for o in &score.outcomes {
        println!(
            "GT defect {}: tracks {:?}, seen in {} of {} epochs, {:?} (GT implies {:?}){}",
            o.truth_id,
            o.tracks,
            o.epochs_seen,
            o.epochs_present,
            o.state,
            o.expected,
            if o.mixed_with.is_empty() {
                String::new()
            } else {
                format!(", mixed with {:?}", o.mixed_with)
            }
        );
    }
    let total = epochs[3].truth.len().max(epochs[0].truth.len());
    assert!(score.total >= total, "every defect scored: {score:?}");
    assert_eq!(score.correct, score.total, "{score:?}");
    assert_eq!(score.spurious_tracks, 0);
}
