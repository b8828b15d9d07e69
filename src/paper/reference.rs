//! The paper's published numbers, typed in from El Wafi et al., "Intelligent Robot in Unknown
//! Environments: Walk Path Using Q-Learning and Deep Q-Learning", Automation 2025, 6(1), 12. Each
//! constant names its table. The report prints ours beside these.

/// Table 2 (the 61 x 21 maze): branching factor.
pub const TABLE2_BRANCHING: f64 = 2.5;
/// Table 2: obstacle density (wall cells / all cells).
pub const TABLE2_WALL_DENSITY: f64 = 0.42;
/// Table 2: shortest path from start to goal, in steps.
pub const TABLE2_SHORTEST_PATH: u32 = 93;
/// Table 2: open-space ratio (passable cells / all cells).
pub const TABLE2_OPEN_RATIO: f64 = 0.58;

/// Tables 3 and 4: the learning rate of each of the nine (alpha, gamma, epsilon) cases.
pub const CASE_ALPHA: [f64; 9] = [0.2, 0.5, 0.7, 0.5, 0.7, 0.2, 0.5, 0.7, 0.2];
/// Tables 3 and 4: the discount of each case.
pub const CASE_GAMMA: [f64; 9] = [0.5, 0.7, 0.9, 0.9, 0.5, 0.9, 0.7, 0.7, 0.5];
/// Tables 3 and 4: the exploration rate of each case (unused in Table 4, which runs without ε).
pub const CASE_EPSILON: [f64; 9] = [0.1, 0.3, 0.5, 0.1, 0.3, 0.5, 0.1, 0.3, 0.1];

/// Table 3: "Average time using ε (s)" per case (MATLAB, 50 repeats).
pub const TABLE3_SECONDS_EPS: [f64; 9] =
    [1127.50, 1046.25, 968.25, 1152.22, 1048.0, 975.75, 1156.2, 1061.60, 955.75];

/// Table 4: "Average time without ε (s)" per case.
pub const TABLE4_SECONDS_GREEDY: [f64; 9] =
    [1803.50, 1818.25, 1790.75, 1813.95, 1795.60, 1855.75, 1822.23, 1793.60, 1799.50];

/// Table 5: the nine networks' hidden widths, 2000 iterations each.
pub const TABLE5_HIDDEN: [u32; 9] = [20, 20, 15, 10, 25, 5, 30, 18, 15];
/// Table 5: iterations (episodes) each network trained for.
pub const TABLE5_ITERATIONS: u32 = 2000;
/// Table 5: "Time of iterations (s)".
pub const TABLE5_SECONDS: [f64; 9] = [19.0, 20.0, 13.0, 8.0, 28.0, 6.0, 40.0, 24.0, 12.0];
/// Table 5: "Regression" (R of MATLAB's regression plot, read as R^2 in Table 6).
pub const TABLE5_REGRESSION: [f64; 9] =
    [0.84126, 0.74918, 0.84455, 0.90177, 0.69201, 0.62031, 0.88963, 0.88704, 0.86965];

/// Table 6: average learning time (s) of Q-learning with ε-greedy.
pub const TABLE6_SECONDS_EPS: f64 = 1048.04;
/// Table 6: average learning time (s) of Q-learning without ε-greedy.
pub const TABLE6_SECONDS_GREEDY: f64 = 1801.57;
/// Table 6: average learning time (s) of DQN.
pub const TABLE6_SECONDS_DQN: f64 = 18.88;
/// Table 6: the claimed improvement of DQN over Q-learning with ε, in percent.
pub const TABLE6_DQN_FASTER_PERCENT: f64 = 98.2;
