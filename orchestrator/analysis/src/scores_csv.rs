//! Scores that come from elsewhere: a CSV with one row per run (configuration as region names,
//! object, seed, score).
//!
//! The header names the columns (any order, case-insensitive): `config` (or `configuration`,
//! `regions`), `object` (optional, default `-`), `seed` (optional, default the row number) and
//! `score`, and optionally `epochs` (the run's curve length) and `planned_epochs` (its budget),
//! which flag runs whose curves are short ([`short_runs`]). A configuration is region or group names separated by `+`, `;`, `|` or spaces
//! (commas inside double quotes too); empty or `none` is no touch.

use crate::importance::Observation;
use tactile_core::TactileConfig;
use tactile_core::regions::resolve_name;

/// One row of a scores CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreRow {
    /// 1-based line in the file.
    pub line: usize,
    /// Object.
    pub object: String,
    /// The run.
    pub obs: Observation,
    /// Epochs its curve has (`epochs` column).
    pub epochs: Option<u64>,
    /// Epochs it was planned for (`planned_epochs` column).
    pub planned: Option<u64>,
}

/// The rows whose curves are shorter than the smoothing `window` or than their planned epochs,
/// as warnings that name the line (`scores.csv:3: FFdis+THdis (tennis) seed 0: 30 of 200 planned
/// epochs`).
pub fn short_runs(name: &str, rows: &[ScoreRow], window: usize) -> Vec<String> {
    rows.iter()
        .filter_map(|r| {
            let flags =
                crate::curve::flags(usize::try_from(r.epochs?).unwrap_or(usize::MAX), r.planned.unwrap_or(0), window);
            (!flags.is_empty()).then(|| {
                let what: Vec<String> = flags.iter().map(ToString::to_string).collect();
                format!("{name}:{}: {} ({}) seed {}: {}", r.line, r.obs.config, r.object, r.obs.seed, what.join("; "))
            })
        })
        .collect()
}

fn split_csv_line(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            c => cur.push(c),
        }
    }
    out.push(cur);
    out.into_iter().map(|s| s.trim().to_string()).collect()
}

/// Parse a configuration cell.
pub fn parse_config(cell: &str) -> Result<TactileConfig, String> {
    let mut idx = Vec::new();
    for name in cell
        .split(|c: char| c == '+' || c == ';' || c == '|' || c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
    {
        if name == "none" {
            continue;
        }
        idx.extend(resolve_name(name)?);
    }
    Ok(TactileConfig::from_indices(idx))
}

/// Rows that describe the same run (configuration, object and seed) twice, as warnings naming
/// both lines: the same score twice (a pasted duplicate, which weighs the run double) or two
/// scores (a conflict: which one is the run's?).
pub fn duplicates(name: &str, rows: &[ScoreRow]) -> Vec<String> {
    let mut out = Vec::new();
    for (i, a) in rows.iter().enumerate() {
        if let Some(b) =
            rows[..i].iter().find(|b| b.obs.config == a.obs.config && b.object == a.object && b.obs.seed == a.obs.seed)
        {
            let what = if b.obs.score == a.obs.score { "repeats" } else { "conflicts with" };
            out.push(format!(
                "{name}:{}: {} ({}) seed {} {what} line {} (score {} against {}): both rows are used; remove the one that is not the run's",
                a.line, a.obs.config, a.object, a.obs.seed, b.line, a.obs.score, b.obs.score
            ));
        }
    }
    out
}

/// Parse a scores CSV; errors name the line (`name:LINE: ...`). A UTF-8 byte-order mark (as
/// spreadsheet programs write) is skipped.
pub fn parse(name: &str, text: &str) -> Result<Vec<ScoreRow>, String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((hl, header)) = lines.next() else {
        return Err(format!("{name}: empty file; expected a header `config,object,seed,score`"));
    };
    let cols: Vec<String> = split_csv_line(header).into_iter().map(|c| c.to_ascii_lowercase()).collect();
    let find = |names: &[&str]| cols.iter().position(|c| names.contains(&c.as_str()));
    let Some(ci) = find(&["config", "configuration", "regions"]) else {
        return Err(format!("{name}:{}: no `config` column in the header (found {})", hl + 1, cols.join(", ")));
    };
    let Some(si) = find(&["score"]) else {
        return Err(format!("{name}:{}: no `score` column in the header (found {})", hl + 1, cols.join(", ")));
    };
    let oi = find(&["object"]);
    let seedi = find(&["seed"]);
    let epochsi = find(&["epochs"]);
    let plannedi = find(&["planned_epochs", "planned"]);
    let count = |j: Option<usize>, cells: &[String], n: usize, what: &str| -> Result<Option<u64>, String> {
        match j {
            Some(j) if !cells[j].is_empty() => cells[j]
                .parse()
                .map(Some)
                .map_err(|_| format!("{name}:{n}: {what} `{}` is not a non-negative integer", cells[j])),
            _ => Ok(None),
        }
    };
    let mut out = Vec::new();
    for (i, line) in lines {
        let n = i + 1;
        let cells = split_csv_line(line);
        if cells.len() != cols.len() {
            return Err(format!("{name}:{n}: {} fields, the header has {}", cells.len(), cols.len()));
        }
        let config = parse_config(&cells[ci]).map_err(|e| format!("{name}:{n}: {e}"))?;
        let score: f64 = cells[si].parse().map_err(|_| format!("{name}:{n}: score `{}` is not a number", cells[si]))?;
        if !score.is_finite() {
            return Err(format!("{name}:{n}: score `{}` is not a finite number", cells[si]));
        }
        let seed = match seedi {
            Some(j) => cells[j]
                .parse()
                .map_err(|_| format!("{name}:{n}: seed `{}` is not a non-negative integer", cells[j]))?,
            None => n as u64,
        };
        let object = oi.map_or_else(|| "-".to_string(), |j| cells[j].clone());
        let epochs = count(epochsi, &cells, n, "epochs")?;
        let planned = count(plannedi, &cells, n, "planned_epochs")?;
        out.push(ScoreRow { line: n, object, obs: Observation { config, seed, score }, epochs, planned });
    }
    if out.is_empty() {
        return Err(format!("{name}: no rows after the header"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_parse_and_unknown_regions_name_the_line() {
        let t = "config,object,seed,score\nTHdis+FFdis,tennis,0,12.5\n\"MFpalm, THpalm\",tennis,1,3\nnone,golf,0,1\n";
        let rows = parse("s.csv", t).expect("parses");
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[0].obs.config.len(), 2);
        assert_eq!(rows[1].obs.config.to_string(), "MFpalm+THpalm");
        assert!(rows[2].obs.config.is_empty());
        let e = parse("s.csv", "config,score\nTHdis,1\nTHdist,2\n").expect_err("an error");
        assert!(e.starts_with("s.csv:3: unknown region `THdist`") && e.contains("did you mean `THdis`"), "{e}");
        let e = parse("s.csv", "config,score\nTHdis,abc\n").expect_err("an error");
        assert!(e.contains("s.csv:2: score `abc`"), "{e}");
        assert!(parse("s.csv", "regions\nTHdis\n").expect_err("an error").contains("no `score` column"));
        assert!(
            parse("s.csv", "config,score\nTHdis,\n")
                .expect_err("a missing score")
                .contains("s.csv:2: score `` is not a number"),
            "a missing score is not a 0"
        );
    }

    #[test]
    fn a_byte_order_mark_is_skipped_and_duplicate_rows_are_named() {
        let rows = parse("s.csv", "\u{feff}config,seed,score\nTHdis,0,1\nTHdis,0,1\nTHdis,0,2.5\nFFdis,0,3\n")
            .expect("a BOM is not part of the header");
        let w = duplicates("s.csv", &rows);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].starts_with("s.csv:3: THdis (-) seed 0 repeats line 2"), "{}", w[0]);
        assert!(w[1].starts_with("s.csv:4: THdis (-) seed 0 conflicts with line 2"), "{}", w[1]);
    }

    #[test]
    fn short_curves_in_a_csv_are_flagged_with_their_line() {
        let t = "config,object,seed,score,epochs,planned_epochs\nTHdis+FFdis,tennis,0,12.5,200,200\nTHdis+MFdis,tennis,0,9,30,200\nTHdis,tennis,1,9,,\n";
        let rows = parse("s.csv", t).expect("parses");
        assert_eq!((rows[1].epochs, rows[1].planned, rows[2].epochs), (Some(30), Some(200), None));
        assert_eq!(
            short_runs("s.csv", &rows, 50),
            vec![
                "s.csv:3: MFdis+THdis (tennis) seed 0: 30 epochs, fewer than \
            the 50-epoch smoothing window; 30 of 200 planned epochs"
                    .to_string()
            ]
        );
        assert!(
            parse("s.csv", "config,score,epochs\nTHdis,1,many\n")
                .expect_err("an error")
                .contains("s.csv:2: epochs `many`")
        );
    }
}
