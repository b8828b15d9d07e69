//! The rewards of a move: what the environment pays and what value iteration assumes.

use super::MazeError;

/// Smallest non-zero reward magnitude (above f32 subnormals, which a GPU may flush to zero).
pub const MIN_REWARD: f32 = 1e-30;
/// Largest reward magnitude (so returns over millions of steps stay finite).
pub const MAX_REWARD: f32 = 1e30;

/// Reward options. Defaults: goal +1, step 0, wall bump 0.
///
/// Why no step penalty by default: with a discount, Q*(s, a) is then `gamma^d` (d the distance
/// to the goal after the move), so neighbouring cells differ by a factor of gamma and a greedy
/// policy in f32 finds the shortest path even 93 steps out at the paper's gamma = 0.5. With a step
/// penalty of -0.1 the values near the start are `-0.1 / (1 - gamma) + 10 gamma^d`, and at
/// gamma = 0.7 the goal term (~1e-13) vanishes below f32's resolution of the penalty term: every
/// action ties and no learner can find the path. Penalties remain an option.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rewards {
    /// For the move that enters a goal cell.
    pub goal: f32,
    /// For any other move that changes cell.
    pub step: f32,
    /// For a move into a wall or off the grid (the agent stays in place).
    pub wall: f32,
}

impl Default for Rewards {
    fn default() -> Self {
        Self { goal: 1.0, step: 0.0, wall: 0.0 }
    }
}

impl Rewards {
    /// Errors for non-finite rewards, or magnitudes the devices cannot sum alike, naming the
    /// setting (`reward_goal`, `reward_step`, `reward_wall`).
    pub fn validate(&self) -> Result<(), MazeError> {
        for (name, v) in [("reward_goal", self.goal), ("reward_step", self.step), ("reward_wall", self.wall)]
        {
            if !v.is_finite() {
                return Err(MazeError::option(name, format!("{v} is not a finite number")));
            }
            // GPUs may flush subnormals to zero and need not handle infinities; keep rewards where
            // both backends compute the same sums.
            if v != 0.0 && !(MIN_REWARD..=MAX_REWARD).contains(&v.abs()) {
                return Err(MazeError::option(
                    name,
                    format!("{v} is outside the supported magnitude [{MIN_REWARD:e}, {MAX_REWARD:e}] (or 0)"),
                ));
            }
        }
        Ok(())
    }
}
