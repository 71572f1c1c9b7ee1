//! `tactile setup` and `tactile doctor`: the Python worker environment.

use crate::failure::EXIT_FAILED;
use crate::pyenv::{self, EnvState, PyEnv};
use crate::scratch::Scratch;
use anyhow::Result;
use std::process::ExitCode;
use std::time::Instant;

pub fn setup(force: bool) -> Result<ExitCode> {
    PyEnv::locate().setup(force)?;
    Ok(ExitCode::SUCCESS)
}

pub fn doctor() -> Result<ExitCode> {
    let env = PyEnv::locate();
    let mut ok = true;
    println!(
        "(the checks start the worker's Python three times: to read its versions, importing torch, MuJoCo and \
         rl_games; to find the GPUs and compile a Warp kernel on each device; to render the hand offscreen as the \
         report does; each says how long it took)"
    );
    println!("project root     {}", env.root.display());
    match pyenv::base_python() {
        Ok(p) => println!("base python      {}", p.display()),
        Err(e) => {
            ok = false;
            println!("base python      PROBLEM: {e}");
        }
    }
    let state = env.state()?;
    println!("environment      {} ({})", env.venv.display(), state.describe());
    if state == EnvState::Missing {
        println!("hint: run `tactile setup` (or any `tactile run`, which sets it up)");
        return Ok(ExitCode::from(EXIT_FAILED));
    }
    ok &= state == EnvState::Current;
    let t = Instant::now();
    match env.info() {
        Ok(info) => {
            println!(
                "interpreter      {} (started and imported in {:.1} s)",
                info["executable"].as_str().unwrap_or("?"),
                t.elapsed().as_secs_f64()
            );
            if let Some(v) = info["versions"].as_object() {
                for (k, v) in v {
                    println!("  {k:<19}{}", v.as_str().unwrap_or("?"));
                }
            }
            println!("MuJoCo           {}", info["mujoco_version"].as_str().unwrap_or("?"));
            match pyenv::check_native(&info) {
                Ok(()) => println!(
                    "native module    matches this tactile (catalog {}, protocol v{})",
                    info["native"]["catalog_hash"].as_str().unwrap_or("").chars().take(12).collect::<String>(),
                    info["native"]["protocol"]
                ),
                Err(e) => {
                    ok = false;
                    println!("native module    PROBLEM: {e}");
                }
            }
        }
        Err(e) => {
            ok = false;
            println!("interpreter      PROBLEM: {e}");
        }
    }
    let t = Instant::now();
    match env.gpu_info() {
        Ok(gpu) => {
            ok &= print_gpu(&gpu);
            println!("  (the GPU check took {:.1} s)", t.elapsed().as_secs_f64());
        }
        Err(e) => {
            ok = false;
            println!("GPU check        PROBLEM: {e}");
        }
    }
    report_needs();
    if !ok && state == EnvState::Stale {
        println!("hint: run `tactile setup` to update the environment");
    }
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}

/// What `tactile report` needs besides the worker: a font for the PNG figures' text and an
/// offscreen OpenGL context for the painted hand. Without either the report is still written
/// (SVGs, or no painted hand, with a note), so these are warnings, not failures.
fn report_needs() {
    match tactile_analysis::plots::png_available() {
        Ok(()) => println!("report figures   a font for the PNG figures' text is installed"),
        Err(e) => println!("report figures   WARNING: {e}"),
    }
    let t = Instant::now();
    let painted = Scratch::new("tactile-doctor").map_err(|e| format!("{e:#}")).and_then(|dir| {
        let job = serde_json::json!({"values": {}, "out": dir.path().join("hand.png"), "size": [96, 120]});
        super::report::run_paint_jobs(&[job], dir.path())
    });
    let gl = std::env::var("MUJOCO_GL").unwrap_or_else(|_| "osmesa".into());
    match painted {
        Ok(()) => {
            println!("report hand      MuJoCo renders offscreen (MUJOCO_GL={gl}; {:.1} s)", t.elapsed().as_secs_f64())
        }
        Err(e) => println!(
            "report hand      WARNING: MuJoCo cannot render offscreen (MUJOCO_GL={gl}), so reports leave the painted \
             hand out: {e}; install OSMesa (`apt-get install libosmesa6`) or set MUJOCO_GL=egl on a GPU machine"
        ),
    }
}

/// The GPU lines of `tactile doctor`; false when a check failed (no GPU at all is not a failure:
/// `task.device = "cpu"` runs everywhere).
fn print_gpu(gpu: &serde_json::Value) -> bool {
    let mut ok = true;
    let t = &gpu["torch"];
    if let Some(e) = t["error"].as_str() {
        ok = false;
        println!("torch CUDA       PROBLEM: {e}");
    } else {
        let names: Vec<&str> = t["devices"].as_array().into_iter().flatten().filter_map(|d| d.as_str()).collect();
        let build = t["cuda_build"].as_str().unwrap_or("none");
        if names.is_empty() {
            println!(
                "torch CUDA       no GPU visible (torch built for CUDA {build}); task.device = \"cuda\" will not run here"
            );
        } else {
            println!("torch CUDA       {} (CUDA {build})", names.join(", "));
        }
    }
    let w = &gpu["warp"];
    if let Some(e) = w["error"].as_str() {
        ok = false;
        println!("MuJoCo Warp      PROBLEM: {e}");
        return ok;
    }
    println!(
        "MuJoCo Warp      {} (Warp {}); CUDA driver {}, toolkit {}",
        w["mujoco_warp"].as_str().unwrap_or("?"),
        w["warp"].as_str().unwrap_or("?"),
        w["cuda_driver"].as_str().unwrap_or("none"),
        w["cuda_toolkit"].as_str().unwrap_or("none")
    );
    if let Some(k) = w["kernels"].as_object() {
        for (device, result) in k {
            let r = result.as_str().unwrap_or("?");
            if !r.starts_with("ok") {
                ok = false;
            }
            println!("  kernel on {device:<9}{}{r}", if r.starts_with("ok") { "" } else { "PROBLEM: " });
        }
    }
    ok
}
