//! The plan reference: every plan field documented once; `docs/plan.md` is generated from it
//! (`tactile plan reference`) and tests check it against the parser.

use super::defaults::{self, toml_value};
use crate::design;
use crate::settings;
use crate::spec::{DEFAULT_BUDGET, DEFAULT_COM_OFFSET};

/// A field's default as the reference shows it.
#[derive(Debug, Clone, Copy)]
pub enum Shown {
    /// The key must be given.
    Required,
    /// In words: it depends on other keys, the catalog or the cluster.
    Words(&'static str),
    /// The value the parser fills in, written as TOML: made from the same constant, so the
    /// reference cannot drift from the parser.
    Value(fn() -> String),
}

impl Shown {
    /// As the reference's `default` column shows it.
    pub fn text(&self) -> String {
        match self {
            Shown::Required => "required".into(),
            Shown::Words(w) => (*w).into(),
            Shown::Value(v) => v(),
        }
    }
}

/// One documented plan field.
#[derive(Debug, Clone, Copy)]
pub struct FieldDoc {
    /// Table (`sweep`, `budget`, `object`, `config`, `regime`, `sensing`, `design`, `task`, `learner`).
    pub table: &'static str,
    /// Key.
    pub key: &'static str,
    /// TOML type.
    pub ty: &'static str,
    /// Default, or `required`.
    pub default: Shown,
    /// Meaning.
    pub doc: &'static str,
}

const fn f(table: &'static str, key: &'static str, ty: &'static str, default: Shown, doc: &'static str) -> FieldDoc {
    FieldDoc { table, key, ty, default, doc }
}

/// Every plan field. `docs/plan.md` is generated from this table (`tactile plan reference`), and
/// tests check it against the parser, so the reference cannot drift from what plans accept.
pub const REFERENCE: &[FieldDoc] = &[
    f(
        "sweep",
        "name",
        "string",
        Shown::Required,
        "Sweep name; the store is `<results_dir>/<name>/`. Letters, digits, `-`, `_`, `.`.",
    ),
    f(
        "sweep",
        "results_dir",
        "string",
        Shown::Value(|| toml_value(defaults::RESULTS_DIR)),
        "Folder of sweep stores, relative to the current directory.",
    ),
    f(
        "sweep",
        "backend",
        "string",
        Shown::Value(|| toml_value(defaults::BACKEND)),
        "`local`: worker processes on this machine. `slurm`: one job array per submission on a Slurm cluster, resources from `[slurm]` (docs/slurm.md).",
    ),
    f(
        "sweep",
        "jobs",
        "integer",
        Shown::Value(|| toml_value(defaults::JOBS)),
        "Workers at once on the local backend; 0 means one per core. `tactile run --jobs` overrides it.",
    ),
    f(
        "sweep",
        "runs_per_gpu",
        "integer",
        Shown::Value(|| toml_value(defaults::RUNS_PER_GPU)),
        "Runs with `task.device = \"cuda\"` that share one GPU at once on the local backend: each worker gets one GPU in `CUDA_VISIBLE_DEVICES`, and at most GPUs × this run at once (docs/gpu.md).",
    ),
    f(
        "sweep",
        "seeds",
        "array of integers",
        Shown::Value(|| toml_value(defaults::SEEDS)),
        "Seeds; every configuration and object runs once per seed.",
    ),
    f(
        "sweep",
        "max_attempts",
        "integer",
        Shown::Value(|| toml_value(defaults::MAX_ATTEMPTS)),
        "Failed attempts (crash, hang) before a run is marked failed.",
    ),
    f(
        "sweep",
        "silence_timeout_s",
        "integer",
        Shown::Value(|| toml_value(defaults::SILENCE_TIMEOUT_S)),
        "Seconds without a line from a worker before it is killed and retried.",
    ),
    f(
        "sweep",
        "tactile_slots",
        "integer",
        Shown::Value(|| toml_value(defaults::TACTILE_SLOTS)),
        "Tactile slots in the observation (6 values each); 0 means the size of the largest configuration, so every run of the sweep trains the same network size.",
    ),
    f(
        "budget",
        "epochs",
        "integer",
        Shown::Required,
        "Epochs per run; an epoch is one rollout of `horizon` x `num_envs` env steps plus its PPO updates (the study: 3000).",
    ),
    f(
        "budget",
        "num_envs",
        "integer",
        Shown::Value(|| toml_value(DEFAULT_BUDGET.num_envs)),
        "Environments stepped together by one worker (the study: 4096 on a GPU).",
    ),
    f(
        "budget",
        "horizon",
        "integer",
        Shown::Value(|| toml_value(DEFAULT_BUDGET.horizon)),
        "Steps per environment per epoch (the study: 16).",
    ),
    f(
        "budget",
        "checkpoint_every",
        "integer",
        Shown::Value(|| toml_value(DEFAULT_BUDGET.checkpoint_every)),
        "Checkpoint every this many epochs, and always at the end.",
    ),
    f(
        "budget",
        "eval_every",
        "integer",
        Shown::Value(|| toml_value(DEFAULT_BUDGET.eval_every)),
        "Record evaluation episodes every this many epochs; 0 records them only at the end.",
    ),
    f(
        "budget",
        "eval_episodes",
        "integer",
        Shown::Value(|| toml_value(DEFAULT_BUDGET.eval_episodes)),
        "Evaluation episodes recorded each time.",
    ),
    f(
        "object",
        "name",
        "string",
        Shown::Required,
        "Catalog object: tennis, golf, golf_real, softball, ellipsoid, cube (`mjcf/objects.toml`).",
    ),
    f(
        "object",
        "size",
        "array of floats",
        Shown::Words("catalog"),
        "MuJoCo size in metres: radius (sphere), semi-axes (ellipsoid) or half-sizes (box).",
    ),
    f("object", "mass", "float", Shown::Words("catalog"), "Mass in kg."),
    f(
        "object",
        "com_offset",
        "array of 3 floats",
        Shown::Value(|| toml_value(DEFAULT_COM_OFFSET)),
        "Offset of the centre of mass from the geometric centre, object frame, metres (non-uniform mass).",
    ),
    f("object", "friction", "float", Shown::Words("catalog"), "Sliding friction of the object's contacts."),
    f("config", "label", "string", Shown::Words("region names"), "Label shown in tables, e.g. `B1`."),
    f(
        "config",
        "regions",
        "array of strings",
        Shown::Required,
        "Region names (`FFdis`, ..., `THpalm`) or groups (`fingertips`, `distal`, `middle`, `proximal`, `palm`, `thumb`, `ff`, `mf`, `rf`, `lf`, `all`); `[]` is no touch.",
    ),
    f(
        "config",
        "baseline",
        "boolean",
        Shown::Value(|| toml_value(defaults::BASELINE)),
        "Run it first. No touch and fingertips-only are baselines anyway.",
    ),
    f(
        "regime",
        "label",
        "string",
        Shown::Required,
        "Name of the regime (letters, digits, `-`, `_`, `.`), e.g. `study`, `noisy`, `blind`. With `[[regime]]` tables every configuration, object and seed runs once under each regime, so a sweep compares touch across observation regimes; list them in the order the question reads (e.g. vision poorer in steps): the report tests whether the touch gain changes along that order (docs/analysis.md, Touch across regimes).",
    ),
    f(
        "regime",
        "task",
        "table",
        Shown::Words("{}"),
        "Task settings of this regime over `[task]` (any `[task]` key, checked as there), e.g. `task = { obs_space = \"blind\" }`; a configuration's own settings (the latitude design's) go on top. Two regimes may not set the same values; one may set none (the plan's `[task]` as it is).",
    ),
    f(
        "sensing",
        "label",
        "string",
        Shown::Words("the encoding"),
        "Name of the sensing model (letters, digits, `-`, `_`, `.`). With `[[sensing]]` tables every configuration with touch, object and seed runs once under each model; a configuration without touch (B1) runs once per seed and object, under `[task]`, as every model's control. The report's section Sensing models compares them (docs/analysis.md). Not beside `[[regime]]` tables or an `adaptive` design.",
    ),
    f(
        "sensing",
        "encoding",
        "string",
        Shown::Required,
        "What each region's sensor reports: `wrench6`, `force3`, `normal`, `magnitude` or `binary` (task.tactile_encoding, docs/environment.md, Sensing models).",
    ),
    f(
        "sensing",
        "threshold",
        "float",
        Shown::Words("[task]'s"),
        "`binary`: contact when |F| exceeds this many newtons (task.tactile_threshold).",
    ),
    f(
        "sensing",
        "range",
        "float",
        Shown::Words("[task]'s"),
        "Saturation of each reported value, N or N·m; 0 none (task.tactile_range).",
    ),
    f(
        "sensing",
        "resolution",
        "float",
        Shown::Words("[task]'s"),
        "Quantisation step of each reported value; 0 none (task.tactile_resolution).",
    ),
    f(
        "sensing",
        "latency",
        "integer",
        Shown::Words("[task]'s"),
        "Control steps between a reading and the policy seeing it (task.tactile_latency).",
    ),
    f(
        "sensing",
        "noise_force",
        "float",
        Shown::Words("[task]'s"),
        "Gaussian noise of each force component before encoding, N (task.tactile_noise_force).",
    ),
    f(
        "sensing",
        "noise_torque",
        "float",
        Shown::Words("[task]'s"),
        "Gaussian noise of each torque component before encoding, N·m (task.tactile_noise_torque).",
    ),
    f(
        "sensing",
        "cost",
        "float",
        Shown::Words("none"),
        "What one region's sensor of this kind costs, in any unit the plan chooses (price, wiring, mass); a configuration costs the sum over its regions. With costs on every model the report draws the Pareto front of cost against score.",
    ),
    f(
        "sensing",
        "region_cost",
        "table",
        Shown::Words("{}"),
        "Costs of particular regions or groups over `cost`, e.g. `region_cost = { THdis = 3.0, palm = 0.5 }`.",
    ),
    f(
        "design",
        "kind",
        "string",
        Shown::Required,
        "A generator of configurations: `baselines` (B1 no touch, B2 the five fingertips), `latitude` (the study's four rows of five regions), `subsets` (`count` pair-balanced configurations of `k` regions), `fixed-plus` (`fixed` regions plus `k` of the others), `explicit` (`configs = [[\"FFdis\", \"THdis\"], ...]`) or `adaptive` (rounds: a pair-balanced first round, then batches chosen from the results to find the best `top` regions; `tactile run` carries it round after round). `tactile report` prints how often each region and pair appears (docs/analysis.md).",
    ),
    f(
        "design",
        "configs",
        "array of arrays of strings",
        Shown::Words("required by `explicit`"),
        "`explicit`: the configurations, each a list of region or group names.",
    ),
    f(
        "design",
        "thumb_middle",
        "string",
        Shown::Value(|| toml_value(design::LATITUDE_THUMB_MIDDLE)),
        "`latitude`: the thumb region of the middle row. The thumb has three regions for four rows: THdis joins the distal row, THprox the proximal row and, by default, also the middle row (it is the thumb's second bone from the tip, as the middle phalanx is for the fingers), THpalm the palm row. `\"none\"` leaves the middle row at four regions.",
    ),
    f(
        "design",
        "k",
        "integer",
        Shown::Words("required by `subsets`, `fixed-plus`, `adaptive`"),
        "Regions drawn per configuration (the study: 5 of 19; 3 of the 14 beside the fingertips).",
    ),
    f(
        "design",
        "count",
        "integer",
        Shown::Words("required by `subsets`, `fixed-plus`"),
        "Configurations to generate; they are distinct, every drawable region appears equally often (counts differ by at most one, two with families) and, with `balance = \"pairs\"`, every pair about equally often. A larger count keeps every configuration of a smaller one. A count that cannot cover every region, or exceeds the distinct configurations, is an error.",
    ),
    f(
        "design",
        "balance",
        "string",
        Shown::Value(|| toml_value(design::SUBSETS_BALANCE.as_str())),
        "`subsets`, `fixed-plus`: `\"pairs\"` builds the configurations one at a time from the least-seen regions and, among those, the least-seen pairs (every pair of regions together about equally often, so the study's estimator is not biased by who a region's partners were; a larger `count` keeps every earlier configuration). `\"regions\"` is the earlier generator (regions balanced, pairs only as a tie-break), kept so plans made with it keep their configurations.",
    ),
    f(
        "design",
        "seed",
        "integer",
        Shown::Value(|| toml_value(design::DESIGN_SEED)),
        "`subsets`, `fixed-plus`, `adaptive`: seed of the random tie-breaks; the same seed gives the same configurations.",
    ),
    f(
        "design",
        "families",
        "boolean",
        Shown::Value(|| toml_value(design::SUBSETS_FAMILIES)),
        "`subsets`, `fixed-plus`: include configurations from the study's families (same phalanx row, same finger, same quadrant, a diagonal of the finger x row grid; cut to `k` or completed): with `balance = \"pairs\"` every other configuration while they last and the regions stay balanced, with `\"regions\"` up to `count / 2` first. Families make the results easier to read one by one but pair some regions more often than others.",
    ),
    f(
        "design",
        "fixed",
        "array of strings",
        Shown::Words("required by `fixed-plus`"),
        "`fixed-plus`, `adaptive`: regions or groups present in every configuration (e.g. `[\"fingertips\"]`).",
    ),
    f(
        "design",
        "move_positions",
        "boolean",
        Shown::Value(|| toml_value(design::LATITUDE_MOVE_POSITIONS)),
        "`latitude`: move the observed positions with the touch sensors (each row's runs set `task.position_points` to the row), as the study did: 'we moved the (position and touch) sensors'.",
    ),
    f(
        "design",
        "pool",
        "array of strings",
        Shown::Words("all 19"),
        "`subsets`, `fixed-plus`, `adaptive`: the regions or groups drawn from (the fixed ones are left out).",
    ),
    f(
        "design",
        "top",
        "integer",
        Shown::Value(|| toml_value(design::ADAPTIVE_TOP as i64)),
        "`adaptive`: the size of the best set of regions to find (the study's best five).",
    ),
    f(
        "design",
        "initial",
        "integer",
        Shown::Value(|| format!("pool size + {}", design::ADAPTIVE_EXTRA_FIRST)),
        "`adaptive`: configurations of the first round, a pair-balanced `subsets` design (enough for the additive model to have residual degrees of freedom).",
    ),
    f(
        "design",
        "batch",
        "integer",
        Shown::Value(|| toml_value(design::ADAPTIVE_BATCH as i64)),
        "`adaptive`: configurations chosen per later round: one at a time, each the not yet planned configuration of `k` pool regions (plus `fixed`) that shrinks most the variance of the differences between a region of the estimated best set and one outside it, weighted by how often the model's posterior draws find that pair out of order (docs/analysis.md, Adaptive search).",
    ),
    f(
        "design",
        "budget",
        "integer",
        Shown::Words("initial + 10 x batch"),
        "`adaptive`: most configurations in all, the first round included; the search stops there if the best set is not separated before.",
    ),
    f(
        "design",
        "confidence",
        "float",
        Shown::Value(|| toml_value(design::ADAPTIVE_CONFIDENCE)),
        "`adaptive`: stop when the probability that the estimated best `top` regions are the best set (within `tolerance`) reaches this: the share of draws from the additive model's approximate posterior in which their summed effect falls short of that draw's best set by at most `tolerance`.",
    ),
    f(
        "design",
        "tolerance",
        "float",
        Shown::Value(|| toml_value(design::ADAPTIVE_TOLERANCE)),
        "`adaptive`: successes of summed effect by which the found set may fall short of the best set of its size and still count as found (0: the exact set).",
    ),
    f(
        "slurm",
        "partition",
        "string",
        Shown::Words("the cluster's default"),
        "`sbatch --partition`. Used only with `backend = \"slurm\"` (docs/slurm.md).",
    ),
    f("slurm", "account", "string", Shown::Words("none"), "`sbatch --account`."),
    f(
        "slurm",
        "cpus_per_task",
        "integer",
        Shown::Value(|| toml_value(defaults::CPUS_PER_TASK)),
        "`sbatch --cpus-per-task`: cores of one run's job.",
    ),
    f("slurm", "mem", "string", Shown::Words("the cluster's default"), "`sbatch --mem`, e.g. `\"4G\"`."),
    f(
        "slurm",
        "time",
        "string",
        Shown::Words("the partition's limit"),
        "`sbatch --time`: `\"MM\"`, `\"HH:MM:SS\"` or `\"D-HH:MM:SS\"`. A run that needs longer is resubmitted and continues from its checkpoint.",
    ),
    f(
        "slurm",
        "array_throttle",
        "integer",
        Shown::Value(|| toml_value(defaults::ARRAY_THROTTLE)),
        "Array tasks running at once (`--array=0-N%K`); 0 is no limit.",
    ),
    f(
        "slurm",
        "gres",
        "string",
        Shown::Words("unset"),
        "Generic resources of each array task (`--gres`), e.g. `\"gpu:1\"`, `\"gpu:a100:1\"`, or `\"shard:1\"` to pack several runs on one GPU where the cluster shares GPUs (docs/gpu.md).",
    ),
    f(
        "slurm",
        "extra_sbatch",
        "array of strings",
        Shown::Words("[]"),
        "More `#SBATCH` options, one per entry, e.g. `[\"--qos=long\", \"--constraint=avx2\"]`. Options tactile sets itself (`--array`, `--output`, `--job-name`, ...) are refused.",
    ),
    f(
        "slurm",
        "setup",
        "array of strings",
        Shown::Words("[]"),
        "Shell lines run in the job before the worker, e.g. `[\"module load python/3.11\"]`.",
    ),
    f(
        "slurm",
        "python",
        "string",
        Shown::Words("the project's worker environment"),
        "Absolute path of the Python that runs the worker on the compute nodes (it needs the `tactile` package); it must be on a filesystem they share, as must the store.",
    ),
    f(
        "slurm",
        "report_after",
        "boolean",
        Shown::Value(|| toml_value(defaults::REPORT_AFTER)),
        "Submit `tactile report <store>` as a job that runs after the array (`--dependency=afterany`).",
    ),
    f(
        "slurm",
        "stop_before_limit_s",
        "integer",
        Shown::Value(|| toml_value(defaults::STOP_BEFORE_LIMIT_S)),
        "Seconds before the time limit at which Slurm sends SIGTERM so the worker checkpoints (`--signal=B:TERM@N`); 0 sends nothing.",
    ),
    f(
        "slurm",
        "poll_s",
        "integer",
        Shown::Value(|| toml_value(defaults::POLL_S)),
        "Seconds between looks at the queue (`squeue`, `sacct`) while `tactile run` watches.",
    ),
];

/// The plan reference as Markdown (what `docs/plan.md` holds).
pub fn reference_markdown() -> String {
    let mut out = String::from(
        "# Plan reference\n\nA plan is a TOML file; `tactile plan check FILE` validates it and prints its runs.\n\
         Unknown keys, wrong types, unknown regions or objects, duplicates and impossible budgets are errors\n\
         with the file, line and column. This page is generated by `tactile plan reference`; a test keeps it\n\
         in step with the parser.\n",
    );
    let mut table = "";
    for d in REFERENCE {
        if d.table != table {
            table = d.table;
            let header = match table {
                "object" | "config" | "regime" | "sensing" | "design" => format!("[[{table}]]"),
                _ => format!("[{table}]"),
            };
            out.push_str(&format!("\n## `{header}`\n\n| key | type | default | meaning |\n|---|---|---|---|\n"));
        }
        out.push_str(&format!("| `{}` | {} | {} | {} |\n", d.key, d.ty, d.default.text(), d.doc));
    }
    for schema in [settings::TASK, settings::LEARNER] {
        out.push_str(&format!(
            "\n## `[{0}]`\n\nEvery key is checked by `tactile plan check` (type, bounds, did-you-mean); a run's `spec.json` holds every {0} setting, defaults filled in.\n",
            schema.section
        ));
        out.push_str(&settings::reference_markdown(&schema));
    }
    out
}
