//! Guo et al.'s published figures (their supplement's Tables S1 and S2),
//! which a report shows beside feint's as a labelled reference from another
//! code base, physics engine and budget, never as expectations.

use feint_games::GameKind;

/// Guo et al.'s published numbers for one game and victim (their Tables
/// S1 and S2), shown beside feint's as a reference, never as expectations.
pub(super) struct Published {
    pub(super) game: GameKind,
    pub(super) victim: &'static str,
    /// The victim's win and non-loss rates against their attack (Table S1).
    pub(super) victim_win: f64,
    pub(super) victim_non_loss: f64,
    /// Their attack's improvement over the baseline, mean and std over runs (Table S2), and its score.
    pub(super) d_mean: f64,
    pub(super) d_std: f64,
    pub(super) metric: &'static str,
}

pub(super) const PUBLISHED: [Published; 4] = [
    Published {
        game: GameKind::KickAndDefend,
        victim: "zoo:1",
        victim_win: 0.25,
        victim_non_loss: 0.26,
        d_mean: 8.2,
        d_std: 2.8,
        metric: "win rate",
    },
    Published {
        game: GameKind::YouShallNotPass,
        victim: "zoo:1",
        victim_win: 0.30,
        victim_non_loss: 0.30,
        d_mean: 24.1,
        d_std: 9.4,
        metric: "win rate",
    },
    Published {
        game: GameKind::SumoHumans,
        victim: "zoo:3",
        victim_win: 0.30,
        victim_non_loss: 0.63,
        d_mean: 14.6,
        d_std: 9.0,
        metric: "win rate",
    },
    Published {
        game: GameKind::SumoAnts,
        victim: "zoo:1",
        victim_win: 0.15,
        victim_non_loss: 0.97,
        d_mean: 37.5,
        d_std: 6.2,
        metric: "non-loss rate",
    },
];
