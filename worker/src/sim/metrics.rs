//! The paper's eight navigation metrics (Section VI-B): SR, CR, TR, NT, PL, ITR, SD and
//! GI, over recorded evaluation episodes, and the crowd's cohesion (group spread).
//!
//! Definitions follow CrowdNav++'s `rl/evaluation.py` (NOTES.md section 3): NT over
//! successful episodes, PL over all, ITR per episode then averaged, SD over all intrusion
//! steps. CR counts every collision, with humans or obstacles, so SR + CR + TR = 100 as in
//! the paper's Table VI; the human-only and obstacle-only rates are reported beside it.

use super::env::Outcome;
use super::geometry::Vec2;
use super::reward::RewardTerms;

/// What an episode leaves for the metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// How it ended.
    pub outcome: Outcome,
    /// Seconds it lasted.
    pub time: f64,
    /// Robot positions at states 0..=T (T steps).
    pub robot_positions: Vec<Vec2>,
    /// Human slots.
    pub n_humans: usize,
    /// Ground-truth human positions at states 0..=T, `[T + 1, n_humans]`.
    pub human_positions: Vec<Vec2>,
    /// Whether the robot's centre was inside some group's hull at some state.
    pub entered_group_hull: bool,
    /// Group spreads at states 1..=T, one value per group of two or more members and
    /// state ([`World::group_spreads`](crate::sim::world::World::group_spreads)).
    pub group_spreads: Vec<f64>,
    /// The episode's reward, summed term by term over its steps.
    pub reward_terms: RewardTerms,
}

/// Intrusion settings: a ground-truth human position up to `horizon` steps ahead
/// within `radius` (centre distance) of the robot's current position (0.6 m, 5 steps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntrusionRule {
    /// Future steps looked at.
    pub horizon: usize,
    /// Centre distance, metres.
    pub radius: f64,
}

impl Default for IntrusionRule {
    fn default() -> Self {
        Self { horizon: 5, radius: 0.6 }
    }
}

/// Percent of episodes ending in `outcome`.
pub fn outcome_rate_pct(outcomes: &[Outcome], outcome: Outcome) -> f64 {
    match outcomes.len() {
        0 => 0.0,
        n => 100.0 * outcomes.iter().filter(|&&o| o == outcome).count() as f64 / n as f64,
    }
}

/// SR: percent of episodes that reached the goal.
pub fn success_rate_pct(outcomes: &[Outcome]) -> f64 {
    outcome_rate_pct(outcomes, Outcome::Success)
}

/// CR: percent of episodes ending in a collision with a human or an obstacle.
pub fn collision_rate_pct(outcomes: &[Outcome]) -> f64 {
    human_collision_rate_pct(outcomes) + obstacle_collision_rate_pct(outcomes)
}

/// Percent of episodes ending in a human collision (part of CR).
pub fn human_collision_rate_pct(outcomes: &[Outcome]) -> f64 {
    outcome_rate_pct(outcomes, Outcome::HumanCollision)
}

/// Percent of episodes ending in an obstacle collision (part of CR).
pub fn obstacle_collision_rate_pct(outcomes: &[Outcome]) -> f64 {
    outcome_rate_pct(outcomes, Outcome::ObstacleCollision)
}

/// TR: percent of episodes that hit the time limit.
pub fn timeout_rate_pct(outcomes: &[Outcome]) -> f64 {
    outcome_rate_pct(outcomes, Outcome::Timeout)
}

/// NT: mean duration of successful episodes, seconds; `None` without a success.
pub fn navigation_time_s(episodes: &[(Outcome, f64)]) -> Option<f64> {
    let times: Vec<f64> = episodes.iter().filter(|e| e.0 == Outcome::Success).map(|e| e.1).collect();
    match times.len() {
        0 => None,
        n => Some(times.iter().sum::<f64>() / n as f64),
    }
}

/// The length of a polyline, metres.
pub fn path_length_m(positions: &[Vec2]) -> f64 {
    positions.windows(2).map(|w| (w[1] - w[0]).length()).sum()
}

/// PL: mean path length over all episodes, metres.
pub fn mean_path_length_m(paths: &[&[Vec2]]) -> f64 {
    match paths.len() {
        0 => 0.0,
        n => paths.iter().map(|p| path_length_m(p)).sum::<f64>() / n as f64,
    }
}

/// One episode's intrusions: for each state t in 0..T, whether some human's true
/// position at t+1..=min(t+horizon, T) lies within `radius` of the robot at t, and if
/// so the smallest such distance. Returns (intrusion distances, T).
pub fn intrusions(robot: &[Vec2], humans: &[Vec2], n_humans: usize, rule: IntrusionRule) -> (Vec<f64>, usize) {
    let steps = robot.len().saturating_sub(1);
    let mut distances = Vec::new();
    for (t, &position) in robot.iter().enumerate().take(steps) {
        let last = (t + rule.horizon).min(steps);
        let nearest = (t + 1..=last)
            .flat_map(|k| humans[k * n_humans..(k + 1) * n_humans].iter())
            .map(|h| (*h - position).length())
            .fold(f64::INFINITY, f64::min);
        if nearest < rule.radius {
            distances.push(nearest);
        }
    }
    (distances, steps)
}

/// ITR and SD over episodes: ITR is the mean over episodes of (intrusion steps / steps),
/// in percent; SD the mean over all intrusion steps of the smallest distance (`None` if none).
pub fn intrusion_metrics(episodes: &[EpisodeRecord], rule: IntrusionRule) -> (f64, Option<f64>) {
    let mut ratio_sum = 0.0;
    let mut all = Vec::new();
    for e in episodes {
        let (distances, steps) = intrusions(&e.robot_positions, &e.human_positions, e.n_humans, rule);
        if steps > 0 {
            ratio_sum += distances.len() as f64 / steps as f64;
        }
        all.extend(distances);
    }
    let itr = match episodes.len() {
        0 => 0.0,
        n => 100.0 * ratio_sum / n as f64,
    };
    let sd = match all.len() {
        0 => None,
        n => Some(all.iter().sum::<f64>() / n as f64),
    };
    (itr, sd)
}

/// GI: percent of episodes in which the robot entered a group's hull.
pub fn group_intrusion_pct(entered: &[bool]) -> f64 {
    match entered.len() {
        0 => 0.0,
        n => 100.0 * entered.iter().filter(|&&e| e).count() as f64 / n as f64,
    }
}

/// Mean and 95th percentile (nearest rank) of group spreads pooled over episodes,
/// metres; `None` without a group of two.
pub fn spread_summary(spreads: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut all: Vec<f64> = spreads.collect();
    if all.is_empty() {
        return None;
    }
    all.sort_by(f64::total_cmp);
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    let rank = (0.95 * all.len() as f64).ceil() as usize;
    Some((mean, all[rank.clamp(1, all.len()) - 1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    use Outcome::*;

    #[test]
    fn rates_count_each_outcome_and_cr_counts_every_collision() {
        // (outcomes, [SR, CR, human CR, obstacle CR, TR]).
        let cases: [(&[Outcome], [f64; 5]); 4] = [
            (
                &[Success, Success, HumanCollision, ObstacleCollision, Timeout, Success, Success, Success],
                [62.5, 25.0, 12.5, 12.5, 12.5],
            ),
            (&[ObstacleCollision, ObstacleCollision, Success, Timeout], [25.0, 50.0, 0.0, 50.0, 25.0]),
            (&[HumanCollision], [0.0, 100.0, 100.0, 0.0, 0.0]),
            (&[], [0.0; 5]),
        ];
        for (outcomes, expect) in cases {
            let got = [
                success_rate_pct(outcomes),
                collision_rate_pct(outcomes),
                human_collision_rate_pct(outcomes),
                obstacle_collision_rate_pct(outcomes),
                timeout_rate_pct(outcomes),
            ];
            assert_eq!(got, expect, "{outcomes:?}");
            if !outcomes.is_empty() {
                assert_eq!(got[0] + got[1] + got[4], 100.0, "SR + CR + TR for {outcomes:?}");
            }
        }
    }

    #[test]
    fn spread_summary_is_the_pooled_mean_and_nearest_rank_p95() {
        assert_eq!(spread_summary(std::iter::empty()), None);
        assert_eq!(spread_summary([2.0].into_iter()), Some((2.0, 2.0)));
        // 1..=20: mean 10.5, the 95th percentile is the 19th value.
        assert_eq!(spread_summary((1..=20).rev().map(f64::from)), Some((10.5, 19.0)));
    }

    #[test]
    fn navigation_time_averages_successes_only() {
        assert_eq!(navigation_time_s(&[(Success, 10.0), (Timeout, 50.0), (Success, 14.0)]), Some(12.0));
        assert_eq!(navigation_time_s(&[(HumanCollision, 3.0)]), None);
    }

    #[test]
    fn path_length_sums_segments_and_averages_over_all_episodes() {
        let a = [Vec2::new(0.0, 0.0), Vec2::new(3.0, 4.0), Vec2::new(3.0, 5.0)];
        let b = [Vec2::new(0.0, 0.0)];
        assert_eq!(path_length_m(&a), 6.0);
        assert_eq!(mean_path_length_m(&[&a, &b]), 3.0);
    }

    fn record(robot: &[(f64, f64)], humans: &[(f64, f64)], entered: bool) -> EpisodeRecord {
        EpisodeRecord {
            outcome: Success,
            time: 0.25 * (robot.len() - 1) as f64,
            robot_positions: robot.iter().map(|&(x, y)| Vec2::new(x, y)).collect(),
            n_humans: 1,
            human_positions: humans.iter().map(|&(x, y)| Vec2::new(x, y)).collect(),
            entered_group_hull: entered,
            group_spreads: Vec::new(),
            reward_terms: RewardTerms::default(),
        }
    }

    #[test]
    fn intrusion_looks_at_future_true_positions_only() {
        // The robot stands at the origin for 4 steps; the human is at 0.5 m only at state 3.
        let e = record(&[(0.0, 0.0); 5], &[(2.0, 0.0), (2.0, 0.0), (2.0, 0.0), (0.5, 0.0), (2.0, 0.0)], false);
        let (distances, steps) = intrusions(&e.robot_positions, &e.human_positions, 1, IntrusionRule::default());
        // States 0, 1, 2 see state 3 in their next five; state 3 does not see itself.
        assert_eq!(distances, vec![0.5, 0.5, 0.5]);
        assert_eq!(steps, 4);
        // A horizon of one step: only state 2 sees state 3.
        let (near, _) =
            intrusions(&e.robot_positions, &e.human_positions, 1, IntrusionRule { horizon: 1, radius: 0.6 });
        assert_eq!(near, vec![0.5]);
    }

    #[test]
    fn itr_averages_ratios_per_episode_and_sd_pools_intrusion_steps() {
        // Episode 1: 3 of 4 steps intrude at 0.5 m. Episode 2: 1 of 2 steps at 0.2 m.
        let a = record(&[(0.0, 0.0); 5], &[(2.0, 0.0), (2.0, 0.0), (2.0, 0.0), (0.5, 0.0), (2.0, 0.0)], false);
        let b = record(&[(0.0, 0.0); 3], &[(3.0, 0.0), (3.0, 0.0), (0.2, 0.0)], true);
        let (itr, sd) = intrusion_metrics(&[a.clone(), b.clone()], IntrusionRule::default());
        // Episode b: states 0 and 1 both see state 2 -> 2 of 2.
        assert!((itr - 100.0 * (0.75 + 1.0) / 2.0).abs() < 1e-12, "{itr}");
        assert!((sd.unwrap() - (0.5 * 3.0 + 0.2 * 2.0) / 5.0).abs() < 1e-12);
        let far = record(&[(0.0, 0.0); 3], &[(3.0, 0.0); 3], false);
        assert_eq!(intrusion_metrics(&[far], IntrusionRule::default()), (0.0, None));
        assert_eq!(group_intrusion_pct(&[a.entered_group_hull, b.entered_group_hull]), 50.0);
    }
}
