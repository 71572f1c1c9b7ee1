//! The layout of a run folder: the names of the files the orchestrator and the worker share.
//! The store's `RunPaths` and the worker's `RunPaths` both read them from here.

/// The run spec, written by the orchestrator.
pub const SPEC: &str = "spec.json";
/// The outcome of a finished run, written by the worker last.
pub const RESULT: &str = "result.json";
/// Per-epoch metrics (JSON lines).
pub const METRICS: &str = "metrics.jsonl";
/// Checkpoints.
pub const CHECKPOINTS: &str = "checkpoints";
/// Recorded evaluation episodes (MCAP).
pub const EPISODES: &str = "episodes";
/// Evaluation summaries (JSON lines).
pub const EVALS: &str = "eval.jsonl";
/// The compiled scene (MJCF).
pub const SCENE: &str = "scene.xml";
/// Per-attempt logs of the orchestrator.
pub const LOGS: &str = "logs";
/// TensorBoard event files of the run's metrics (`tensorboard --logdir results/<sweep>` shows
/// every run of a sweep, each under `<label>_<object>_s<seed>`).
pub const TENSORBOARD: &str = "tensorboard";

/// Checkpoint files in [`CHECKPOINTS`] are `epoch-NNNNN.pt` (the epoch, at least five digits):
/// `torch.save` files, which are zip archives.
pub const CHECKPOINT_PREFIX: &str = "epoch-";
/// See [`CHECKPOINT_PREFIX`].
pub const CHECKPOINT_SUFFIX: &str = ".pt";

/// The checkpoint file of `epoch` in [`CHECKPOINTS`]: `epoch-00012.pt`.
pub fn checkpoint_file(epoch: u64) -> String {
    format!("{CHECKPOINT_PREFIX}{epoch:05}{CHECKPOINT_SUFFIX}")
}

/// Recorded episodes in [`EPISODES`] end with this (MCAP files, see [`episode_file`]).
pub const EPISODE_SUFFIX: &str = ".mcap";

/// The epoch of a checkpoint file named `name` (`epoch-00012.pt` is 12), or `None` when the name
/// is not a checkpoint's (temporary files, files set aside).
pub fn checkpoint_epoch(name: &str) -> Option<u64> {
    let digits = name.strip_prefix(CHECKPOINT_PREFIX)?.strip_suffix(CHECKPOINT_SUFFIX)?;
    if digits.len() < 5 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The recorded evaluation episode `episode` of `epoch`, in [`EPISODES`]:
/// `epoch-00040-ep-02.mcap`.
pub fn episode_file(epoch: u64, episode: u64) -> String {
    format!("epoch-{epoch:05}-ep-{episode:02}{EPISODE_SUFFIX}")
}

/// `(epoch, episode)` of an episode file name written by [`episode_file`], or `None`.
pub fn parse_episode_file(name: &str) -> Option<(u64, u64)> {
    let stem = name.strip_prefix("epoch-")?.strip_suffix(EPISODE_SUFFIX)?;
    let (epoch, episode) = stem.split_once("-ep-")?;
    let digits = |s: &str| s.len() >= 2 && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(epoch) || !digits(episode) {
        return None;
    }
    Some((epoch.parse().ok()?, episode.parse().ok()?))
}

/// Every name, by role.
pub const RUN_FILES: [(&str, &str); 9] = [
    ("spec", SPEC),
    ("result", RESULT),
    ("metrics", METRICS),
    ("checkpoints", CHECKPOINTS),
    ("episodes", EPISODES),
    ("evals", EVALS),
    ("scene", SCENE),
    ("logs", LOGS),
    ("tensorboard", TENSORBOARD),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_names_round_trip() {
        assert_eq!(episode_file(40, 2), "epoch-00040-ep-02.mcap");
        assert_eq!(parse_episode_file(&episode_file(123_456, 101)), Some((123_456, 101)));
        for other in ["epoch-00040-ep-02.mcap.tmp", "epoch-x-ep-02.mcap", "ep-02.mcap", "epoch-00040-ep-.mcap"] {
            assert_eq!(parse_episode_file(other), None, "{other}");
        }
    }

    #[test]
    fn checkpoint_names_give_their_epoch() {
        assert_eq!(checkpoint_epoch("epoch-00012.pt"), Some(12));
        assert_eq!(checkpoint_epoch(&checkpoint_file(12)), Some(12));
        assert_eq!(checkpoint_file(123_456), "epoch-123456.pt");
        assert_eq!(checkpoint_epoch("epoch-123456.pt"), Some(123_456));
        for other in ["epoch-12.pt", ".epoch-00012.pt.tmp-7", "epoch-00012.pt.damaged", "epoch-0001x.pt", "state.pt"] {
            assert_eq!(checkpoint_epoch(other), None, "{other}");
        }
    }
}
