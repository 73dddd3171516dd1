//! Game-based terrain curriculum: after each episode a robot moves up a level when it tracked
//! well on its tile, down when it tracked badly; robots passing the top level are sent to a
//! random level so the hardest tiles never hoard the whole population.

use rand::Rng;

use super::config::CurriculumConfig;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Move {
    Up,
    Down,
    Stay,
}

/// Decides from the episode's mean errors over its commands' tracking windows. An episode
/// that ended before any window (`None`) counts as tracking badly. With position-only commands
/// (`orientation_commanded` false) the orientation, which nothing asks for, is not judged.
pub fn decide(
    c: &CurriculumConfig,
    mean_errors: Option<(f64, f64)>,
    orientation_commanded: bool,
) -> Move {
    match mean_errors {
        None => Move::Down,
        Some((pos, ori_deg)) => {
            let ori_small = !orientation_commanded || ori_deg < c.promote_orientation_deg;
            let ori_large = !orientation_commanded || ori_deg > c.demote_orientation_deg;
            if pos < c.promote_position && ori_small {
                Move::Up
            } else if pos > c.demote_position && ori_large {
                Move::Down
            } else {
                Move::Stay
            }
        }
    }
}

pub fn next_level<R: Rng>(level: usize, num_levels: usize, mv: Move, rng: &mut R) -> usize {
    match mv {
        Move::Up if level + 1 >= num_levels => rng.random_range(0..num_levels),
        Move::Up => level + 1,
        Move::Down => level.saturating_sub(1),
        Move::Stay => level,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn promotion_and_demotion_follow_the_thresholds() {
        let c = CurriculumConfig::default();
        assert_eq!(decide(&c, Some((0.1, 10.0)), true), Move::Up);
        assert_eq!(
            decide(&c, Some((0.1, 30.0)), true),
            Move::Stay,
            "both errors must be small"
        );
        assert_eq!(decide(&c, Some((0.9, 130.0)), true), Move::Down);
        assert_eq!(
            decide(&c, Some((0.9, 60.0)), true),
            Move::Stay,
            "both errors must be large"
        );
        assert_eq!(decide(&c, None, true), Move::Down);
        // Position-only commands: the orientation error does not count either way.
        assert_eq!(decide(&c, Some((0.1, 170.0)), false), Move::Up);
        assert_eq!(decide(&c, Some((0.9, 10.0)), false), Move::Down);
        assert_eq!(decide(&c, Some((0.5, 170.0)), false), Move::Stay);
        assert_eq!(decide(&c, None, false), Move::Down);
    }

    #[test]
    fn levels_move_and_wrap_at_the_top() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        assert_eq!(next_level(3, 10, Move::Up, &mut rng), 4);
        assert_eq!(next_level(0, 10, Move::Down, &mut rng), 0);
        assert_eq!(next_level(5, 10, Move::Stay, &mut rng), 5);
        let tops: Vec<usize> = (0..200)
            .map(|_| next_level(9, 10, Move::Up, &mut rng))
            .collect();
        assert!(tops.iter().all(|&l| l < 10));
        assert!(
            tops.iter().any(|&l| l < 5),
            "passing the top sends robots to random levels"
        );
    }
}
