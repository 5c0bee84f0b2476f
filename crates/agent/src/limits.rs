//! The ranges of numeric options, defined once: the CLI's flag parsers (`src/cli.rs`), the
//! library's option checks ([`crate::setup::RunOptions::validate`],
//! [`crate::eval::EvalOptions::validate`]) and the Python wheel all check values here, so that a
//! value is accepted or refused with the same message everywhere.
//!
//! `check` returns a [`LimitError`] without the value (callers name the option and the value:
//! clap as "invalid value 'X' for '--flag'", the wheel and the library as "name = X: ..." with
//! [`named`]); `parse` reads a command-line string first (negative and out-of-type integers get
//! the range message too).

use std::fmt::{self, Display};

/// What is wrong with a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Problem {
    /// A number outside the range.
    OutOfRange,
    /// Not an integer where one is needed.
    NotInteger,
    /// Not a number where one is needed.
    NotNumber,
    /// NaN or infinite.
    NotFinite,
}

/// A value refused by a range: what is wrong, and the range as a sentence ("the step budget
/// must be an integer from 1 to 100000"). With [`named`], the option and the value come first
/// ("max_steps = 0: ...").
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LimitError {
    /// `name = value`, where the caller named them.
    pub option: Option<String>,
    pub problem: Problem,
    /// The accepted values, as a sentence.
    pub range: String,
}

impl LimitError {
    fn new(problem: Problem, range: String) -> Self {
        LimitError {
            option: None,
            problem,
            range,
        }
    }
}

impl Display for LimitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(o) = &self.option {
            write!(f, "{o}: ")?;
        }
        let what = match self.problem {
            Problem::OutOfRange => "",
            Problem::NotInteger => "not an integer; ",
            Problem::NotNumber => "not a number; ",
            Problem::NotFinite => "not a finite number; ",
        };
        write!(f, "{what}{}", self.range)
    }
}

impl std::error::Error for LimitError {}

/// An integer option's range (inclusive).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntLimit {
    /// What the value is, for the message ("the memory queue's capacity").
    pub what: &'static str,
    pub min: u64,
    pub max: u64,
}

impl IntLimit {
    /// The range as a sentence: what the value is and its bounds.
    pub fn reason(&self) -> String {
        format!(
            "{} must be an integer from {} to {}",
            self.what, self.min, self.max
        )
    }

    fn refuse(&self, problem: Problem) -> LimitError {
        LimitError::new(problem, self.reason())
    }

    /// `v`, or why it is out of range.
    pub fn check(&self, v: u64) -> Result<u64, LimitError> {
        if (self.min..=self.max).contains(&v) {
            Ok(v)
        } else {
            Err(self.refuse(Problem::OutOfRange))
        }
    }

    /// A command-line value: an integer in range.
    pub fn parse(&self, s: &str) -> Result<u64, LimitError> {
        let v: i128 = s
            .trim()
            .parse()
            .map_err(|_| self.refuse(Problem::NotInteger))?;
        u64::try_from(v)
            .map_err(|_| self.refuse(Problem::OutOfRange))
            .and_then(|v| self.check(v))
    }

    /// [`Self::parse`] as `usize`.
    pub fn parse_usize(&self, s: &str) -> Result<usize, LimitError> {
        self.parse(s)
            .and_then(|v| usize::try_from(v).map_err(|_| self.refuse(Problem::OutOfRange)))
    }

    /// [`Self::parse`] as `u32`.
    pub fn parse_u32(&self, s: &str) -> Result<u32, LimitError> {
        self.parse(s)
            .and_then(|v| u32::try_from(v).map_err(|_| self.refuse(Problem::OutOfRange)))
    }
}

/// A float option's range: finite, from `min` (or above it, with `min_open`) to `max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatLimit {
    pub what: &'static str,
    pub min: f32,
    /// The minimum itself is excluded (a positive distance: above 0).
    pub min_open: bool,
    pub max: f32,
    /// " m", "°" or "".
    pub unit: &'static str,
}

impl FloatLimit {
    /// The range as a sentence: what the value is and its bounds.
    pub fn reason(&self) -> String {
        if self.min_open {
            format!(
                "{} must be a number above {} and at most {}{}",
                self.what, self.min, self.max, self.unit
            )
        } else {
            format!(
                "{} must be a number from {} to {}{}",
                self.what, self.min, self.max, self.unit
            )
        }
    }

    fn refuse(&self, problem: Problem) -> LimitError {
        LimitError::new(problem, self.reason())
    }

    /// `v`, or why it is not finite or out of range.
    pub fn check(&self, v: f32) -> Result<f32, LimitError> {
        let above = if self.min_open {
            v > self.min
        } else {
            v >= self.min
        };
        if v.is_finite() && above && v <= self.max {
            Ok(v)
        } else if !v.is_finite() {
            Err(self.refuse(Problem::NotFinite))
        } else {
            Err(self.refuse(Problem::OutOfRange))
        }
    }

    /// A command-line value: a finite number in range (NaN, inf and words are refused).
    pub fn parse(&self, s: &str) -> Result<f32, LimitError> {
        let v: f32 = s
            .trim()
            .parse()
            .map_err(|_| self.refuse(Problem::NotNumber))?;
        self.check(v)
    }
}

/// `r` with the option and its value named, for the wheel's and the library's messages:
/// "name = value: reason".
pub fn named<T: Display, U>(
    name: &str,
    value: T,
    r: Result<U, LimitError>,
) -> Result<U, LimitError> {
    r.map_err(|e| LimitError {
        option: Some(format!("{name} = {value}")),
        ..e
    })
}

/// Capacity n of the memory queue (the queue holds at most this many summaries).
pub const MEMORY: IntLimit = IntLimit {
    what: "the memory queue's capacity",
    min: 1,
    max: 1000,
};
/// The step budget of an episode.
pub const MAX_STEPS: IntLimit = IntLimit {
    what: "the step budget",
    min: 1,
    max: 100_000,
};
/// The controller's motion budget per goal (`--goal-steps`, `--approach-steps`).
pub const GOAL_STEPS: IntLimit = IntLimit {
    what: "the motions per goal",
    min: 1,
    max: 10_000,
};
/// Forward steps towards a view without a floor goal (`--forward-steps`).
pub const FORWARD_STEPS: IntLimit = IntLimit {
    what: "the forward steps",
    min: 1,
    max: 1000,
};
/// N of `--on-model-failure retry:N`: how many more times a failed model call is asked.
pub const MODEL_FAILURE_RETRIES: IntLimit = IntLimit {
    what: "N of retry:N (the re-asks of a failed model call)",
    min: 1,
    max: 10,
};
/// Runs of each episode in an evaluation.
pub const REPEATS: IntLimit = IntLimit {
    what: "the runs per episode",
    min: 1,
    max: 1000,
};
/// Worker threads of an evaluation.
pub const WORKERS: IntLimit = IntLimit {
    what: "the worker threads",
    min: 1,
    max: 256,
};
/// Views `panonav render` and the wheel's `Simulator.panorama` render (evenly spaced).
pub const RENDER_VIEWS: IntLimit = IntLimit {
    what: "the views",
    min: 1,
    max: 36,
};
/// Rendered image width or height (px): wgpu's default texture limit, which every adapter
/// (software rasterisers included) supports.
pub const IMAGE_SIDE: IntLimit = IntLimit {
    what: "the image width and height",
    min: 1,
    max: 8192,
};
/// Rooms of a generated house.
pub const ROOMS: IntLimit = IntLimit {
    what: "the rooms of a house",
    min: 1,
    max: panonav_sim::house::MAX_ROOMS as u64,
};
/// Storeys of a generated house (the second joined to the first by a staircase).
pub const STOREYS: IntLimit = IntLimit {
    what: "the storeys of a house",
    min: 1,
    max: 2,
};
/// Houses of a generated episode set.
pub const HOUSES: IntLimit = IntLimit {
    what: "the houses",
    min: 1,
    max: 1000,
};
/// Episodes per generated house.
pub const EPISODES_PER_HOUSE: IntLimit = IntLimit {
    what: "the episodes per house",
    min: 1,
    max: 10_000,
};
/// Habitat's num_episode_sample.
pub const EPISODE_SAMPLE: IntLimit = IntLimit {
    what: "the number of episodes sampled",
    min: 1,
    max: u32::MAX as u64,
};
/// A seed of this project's generators (start poses, houses, episode sets).
pub const SEED: IntLimit = IntLimit {
    what: "a seed",
    min: 0,
    max: u64::MAX,
};
/// Habitat's seed: NumPy's `np.random.seed` takes 0 to 2^32 - 1.
pub const HABITAT_SEED: IntLimit = IntLimit {
    what: "Habitat's seed (as NumPy's np.random.seed)",
    min: 0,
    max: u32::MAX as u64,
};

/// Navigable-grid cell size (m): the simulator's usable range.
pub const CELL: FloatLimit = FloatLimit {
    what: "the grid cell size",
    min: panonav_sim::NavGridOptions::MIN_CELL_SIZE,
    min_open: false,
    max: panonav_sim::NavGridOptions::MAX_CELL_SIZE,
    unit: " m",
};
/// Largest side (m) of a navigable grid (`GridLimits::max_extent`).
pub const MAX_EXTENT: FloatLimit = FloatLimit {
    what: "the largest grid extent",
    min: 1.0,
    min_open: false,
    max: 100_000.0,
    unit: " m",
};
/// A heading in degrees.
/// The distance from the target's floor point at which the approach stops (`--stop-distance`).
pub const STOP_DISTANCE: FloatLimit = FloatLimit {
    what: "the stop distance",
    min: 0.0,
    min_open: true,
    max: 5.0,
    unit: " m",
};
/// The farthest exploration goal (`--max-goal`).
pub const MAX_GOAL: FloatLimit = FloatLimit {
    what: "the farthest exploration goal",
    min: 0.25,
    min_open: false,
    max: 100.0,
    unit: " m",
};
pub const YAW_DEG: FloatLimit = FloatLimit {
    what: "the heading",
    min: -360.0,
    min_open: false,
    max: 360.0,
    unit: "°",
};
/// Horizontal field of view (degrees) of a rendered view.
pub const HFOV_DEG: FloatLimit = FloatLimit {
    what: "the horizontal field of view",
    min: 1.0,
    min_open: false,
    max: 179.0,
    unit: "°",
};
/// Success distance (m) to a target's box: 0 would leave no navigable cell to stop at.
pub const SUCCESS_DISTANCE: FloatLimit = FloatLimit {
    what: "the success distance",
    min: 0.0,
    min_open: true,
    max: 100.0,
    unit: " m",
};
/// Minimum geodesic start-to-goal distance (m) of sampled starts.
pub const MIN_DISTANCE: FloatLimit = FloatLimit {
    what: "the minimum start-to-goal distance",
    min: 0.0,
    min_open: false,
    max: 1000.0,
    unit: " m",
};
/// Escape radius (m) of the Deadlock Avoidance Test.
pub const ESCAPE_RADIUS: FloatLimit = FloatLimit {
    what: "the escape radius",
    min: 0.0,
    min_open: false,
    max: 1000.0,
    unit: " m",
};
/// How long (s) `--live-wait` waits for a viewer before the episode starts.
pub const LIVE_WAIT_SECS: FloatLimit = FloatLimit {
    what: "the live view's wait for a viewer",
    min: 0.0,
    min_open: false,
    max: 3600.0,
    unit: " s",
};
/// Connections the live view serves at once (`--live-max-viewers`).
pub const LIVE_MAX_VIEWERS: IntLimit = IntLimit {
    what: "the live view's connection cap",
    min: 1,
    max: 1000,
};

// The robot API's own ranges (`crate::robot::RobotConfig`; no CLI flag sets these).

/// A robot's discrete turn (°).
pub const ROBOT_TURN_DEG: FloatLimit = FloatLimit {
    what: "the robot's turn",
    min: 0.0,
    min_open: true,
    max: 180.0,
    unit: "°",
};
/// A robot's forward step (m).
pub const ROBOT_STEP_M: FloatLimit = FloatLimit {
    what: "the robot's forward step",
    min: 0.0,
    min_open: true,
    max: 10.0,
    unit: " m",
};
/// The robot camera's height above the floor (m).
pub const CAMERA_HEIGHT_M: FloatLimit = FloatLimit {
    what: "the camera's height",
    min: 0.0,
    min_open: true,
    max: 10.0,
    unit: " m",
};
/// The robot camera's pitch (°, positive up).
pub const CAMERA_PITCH_DEG: FloatLimit = FloatLimit {
    what: "the camera's pitch",
    min: -90.0,
    min_open: false,
    max: 90.0,
    unit: "°",
};

/// Every integer range above, for the test that the CLI's help states each one.
pub const INT_LIMITS: &[IntLimit] = &[
    MEMORY,
    MAX_STEPS,
    GOAL_STEPS,
    FORWARD_STEPS,
    MODEL_FAILURE_RETRIES,
    REPEATS,
    WORKERS,
    RENDER_VIEWS,
    IMAGE_SIDE,
    ROOMS,
    STOREYS,
    HOUSES,
    EPISODES_PER_HOUSE,
    EPISODE_SAMPLE,
    SEED,
    HABITAT_SEED,
    LIVE_MAX_VIEWERS,
];

/// Every float range above, likewise.
pub const FLOAT_LIMITS: &[FloatLimit] = &[
    CELL,
    MAX_EXTENT,
    STOP_DISTANCE,
    MAX_GOAL,
    YAW_DEG,
    HFOV_DEG,
    SUCCESS_DISTANCE,
    MIN_DISTANCE,
    ESCAPE_RADIUS,
    LIVE_WAIT_SECS,
];

/// The accepted values of the agent's views.
const AGENT_VIEWS: &str = "use 6 (panorama) or 3 (left, ahead, right)";

/// Views of the agent's panorama: 6 (the paper) or 3 (left, ahead, right: the ablation).
pub fn agent_views(v: u64) -> Result<u8, LimitError> {
    match v {
        3 | 6 => Ok(v as u8),
        _ => Err(LimitError::new(Problem::OutOfRange, AGENT_VIEWS.into())),
    }
}

/// [`agent_views`] of a command-line value.
pub fn parse_agent_views(s: &str) -> Result<u8, LimitError> {
    let v: i128 = s
        .trim()
        .parse()
        .map_err(|_| LimitError::new(Problem::NotInteger, AGENT_VIEWS.into()))?;
    agent_views(u64::try_from(v).unwrap_or(0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_what_they_should_with_the_range_in_the_message() {
        assert_eq!(MEMORY.parse("5"), Ok(5));
        for bad in ["0", "-3", "4294967296", "18446744073709551615", "1e3", "x"] {
            let e = MEMORY.parse(bad).unwrap_err().to_string();
            assert!(e.contains("from 1 to 1000"), "{bad}: {e}");
        }
        assert_eq!(YAW_DEG.parse("-90"), Ok(-90.0));
        for bad in ["NaN", "inf", "-inf", "720", "north"] {
            let e = YAW_DEG.parse(bad).unwrap_err().to_string();
            assert!(e.contains("from -360 to 360°"), "{bad}: {e}");
        }
        assert!(SUCCESS_DISTANCE
            .parse("0")
            .unwrap_err()
            .to_string()
            .contains("above 0"));
        assert_eq!(SUCCESS_DISTANCE.parse("0.2"), Ok(0.2));
        assert!(CELL
            .check(f32::NAN)
            .unwrap_err()
            .to_string()
            .contains("not a finite number"));
        assert_eq!(SEED.parse("18446744073709551615"), Ok(u64::MAX));
        assert!(SEED.parse("-1").is_err());
        assert_eq!(parse_agent_views("3"), Ok(3));
        assert!(parse_agent_views("4").is_err() && parse_agent_views("-6").is_err());
        assert_eq!(
            named("memory", 0, MEMORY.check(0)).unwrap_err().to_string(),
            "memory = 0: the memory queue's capacity must be an integer from 1 to 1000"
        );
    }
}
