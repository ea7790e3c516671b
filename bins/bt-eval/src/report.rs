//! The simulation tables, shared by `sim` and `bench`.

use crate::args::ClassesArg;
use crate::episodes::{Episode, Recorded};
use bddl_sim::benchmark::{Difficulty, Suite, Task};
use bt_judge::Prompting;
use metrics::sim::{AttemptOutcome, PaperDifficulty, SimSummary, TaskAttempts, paper_difficulty, summarize_tasks};
use metrics::stats::{Ratio, mean_std};
use metrics::table::{Cell, Table};
use serde_json::{Value, json};
use std::collections::BTreeMap;

/// Model × prompting, in table order.
pub type Group = (String, Prompting);

/// The attempts of every task of every group, from `outcome` of each episode (`None`: left out).
pub fn grouped(
    episodes: &[Episode],
    outcome: impl Fn(&Episode) -> Option<AttemptOutcome>,
) -> BTreeMap<Group, BTreeMap<String, TaskAttempts>> {
    let mut groups: BTreeMap<Group, BTreeMap<String, TaskAttempts>> = BTreeMap::new();
    for e in episodes {
        let Some(o) = outcome(e) else { continue };
        // Duplicates were refused while reading.
        let _ = groups
            .entry((e.model.clone(), e.prompting))
            .or_default()
            .entry(e.task.clone())
            .or_default()
            .insert(e.attempt, o);
    }
    groups
}

fn ours(e: &Episode) -> Option<AttemptOutcome> {
    Some(AttemptOutcome { success: e.success, bt_valid: e.bt_valid })
}

fn pass_header(k: u32, what: &str) -> String {
    if k == 1 { format!("Pass@1 ({what})") } else { format!("Pass@{k} ({what})") }
}

/// The difficulty class of `task` under `classes`, in words (`unclassified` for a task the paper
/// does not classify).
pub fn class_of(task: &Task, classes: ClassesArg) -> String {
    match classes {
        ClassesArg::Paper => task
            .info
            .folder_id
            .parse()
            .ok()
            .and_then(paper_difficulty)
            .map_or_else(|| "unclassified".to_owned(), |c| c.to_string()),
        ClassesArg::Tracker => task.difficulty.to_string(),
    }
}

/// The classes of `classes`, in table order.
fn class_names(classes: ClassesArg) -> Vec<String> {
    match classes {
        ClassesArg::Paper => {
            PaperDifficulty::ALL.iter().map(ToString::to_string).chain(["unclassified".into()]).collect()
        }
        ClassesArg::Tracker => {
            [Difficulty::Low, Difficulty::Medium, Difficulty::High].iter().map(ToString::to_string).collect()
        }
    }
}

/// All tables: per model × prompting, per difficulty class (grouped by `classes`), the per-task
/// matrix, and the comparison with recorded outcomes when episodes carry them. `notes` go under
/// the first table.
pub fn tables(suite: &Suite, episodes: &[Episode], k: u32, classes: ClassesArg, notes: &[String]) -> Vec<Table> {
    let groups = grouped(episodes, ours);
    let class: BTreeMap<&str, String> = suite.tasks().iter().map(|t| (t.id.as_str(), class_of(t, classes))).collect();
    let mut tables = vec![main_table(episodes, &groups, k, notes)];
    tables.push(difficulty_table(&groups, &class, classes, k));
    tables.push(matrix(suite, &groups, &class));
    if episodes.iter().any(|e| e.recorded.is_some()) {
        tables.push(agreement_table(episodes, k));
        tables.push(disagreements(episodes));
    }
    tables
}

fn main_table(
    episodes: &[Episode],
    groups: &BTreeMap<Group, BTreeMap<String, TaskAttempts>>,
    k: u32,
    notes: &[String],
) -> Table {
    let timed = episodes.iter().any(|e| e.time.is_some());
    let mut columns = vec![
        "model".to_owned(),
        "prompting".into(),
        "tasks".into(),
        "attempts".into(),
        "BT-valid (of attempts)".into(),
        "BT-valid (of tasks, first attempt)".into(),
        "SR (first attempt)".into(),
        pass_header(k, &format!("any success in attempts 1–{k}")),
        pass_header(k, "unbiased estimator"),
    ];
    if timed {
        columns.push("time (s)".into());
    }
    let mut t = Table::new("Simulation: BT-valid, SR and Pass@k per model × prompting", columns);
    for ((model, prompting), tasks) in groups {
        let s = summarize_tasks(tasks.values(), k);
        let mut row =
            vec![Cell::text(model), Cell::text(prompting.to_string()), Cell::Int(s.tasks), Cell::Int(s.attempts)];
        row.extend(rates(&s));
        row.push(Cell::MeanStd(s.pass_unbiased, 3));
        if timed {
            let times =
                episodes.iter().filter(|e| &e.model == model && e.prompting == *prompting).filter_map(|e| e.time);
            row.push(Cell::MeanStd(mean_std(times), 1));
        }
        t.push(row);
    }
    t.note(
        "BT-valid: whether BehaviorTree.CPP 4.8.2 would load the tree (bt-validate), as the share of all attempts \
         and as the share of tasks whose attempt 1 does (the paper's denominator: tasks; tasks without an attempt 1 \
         are left out).",
    );
    t.note(
        "SR: share of tasks whose attempt 1 reached the BDDL goal (tasks without an attempt 1 are left out). \
         Pass@k (any): share of tasks with a success among attempts 1..k. Pass@k (unbiased): mean over the tasks \
         with at least k attempts of 1 − C(n−c, k)/C(n, k); equal to the first when n = k.",
    );
    for note in notes {
        t.note(note.clone());
    }
    t
}

fn rates(s: &SimSummary) -> [Cell; 4] {
    [Cell::Ratio(s.bt_valid), Cell::Ratio(s.bt_valid_tasks), Cell::Ratio(s.sr), Cell::Ratio(s.pass_any)]
}

fn difficulty_table(
    groups: &BTreeMap<Group, BTreeMap<String, TaskAttempts>>,
    class: &BTreeMap<&str, String>,
    classes: ClassesArg,
    k: u32,
) -> Table {
    let mut t = Table::new(
        "SR and Pass@k by difficulty class",
        [
            "model",
            "prompting",
            "difficulty",
            "tasks",
            "BT-valid (of tasks, first attempt)",
            "SR (first attempt)",
            &pass_header(k, "any"),
        ],
    );
    for ((model, prompting), tasks) in groups {
        for name in class_names(classes) {
            let of_class: Vec<&TaskAttempts> =
                tasks.iter().filter(|(id, _)| class.get(id.as_str()) == Some(&name)).map(|(_, a)| a).collect();
            // The paper classifies every suite task: no empty "unclassified" rows.
            if of_class.is_empty() && name == "unclassified" {
                continue;
            }
            let s = summarize_tasks(of_class, k);
            t.push([
                Cell::text(model),
                Cell::text(prompting.to_string()),
                Cell::text(name),
                Cell::Int(s.tasks),
                Cell::Ratio(s.bt_valid_tasks),
                Cell::Ratio(s.sr),
                Cell::Ratio(s.pass_any),
            ]);
        }
    }
    t.note(match classes {
        ClassesArg::Paper => {
            "Difficulty classes of the paper's Table II: easy = tasks 00 01 05 06 15 16 18; medium = 07 09 12 17 19; \
             hard = 02 13 14 (`--difficulty tracker` for the reference's experiment tracker's classes)."
        }
        ClassesArg::Tracker => {
            "Difficulty classes of the reference's experiment tracker: low = 1–3 objects, no containers; medium = \
             4–8 objects or open/close containers; high = many objects or complex constraints."
        }
    });
    t
}

/// `✓✗·`: success, failure, missing, for attempts 1..=last.
fn marks(attempts: &TaskAttempts) -> String {
    let last = attempts.iter().map(|(n, _)| n).max().unwrap_or(0);
    (1..=last)
        .map(|n| match attempts.get(n) {
            Some(o) if o.success => '✓',
            Some(_) => '✗',
            None => '·',
        })
        .collect()
}

fn matrix(
    suite: &Suite,
    groups: &BTreeMap<Group, BTreeMap<String, TaskAttempts>>,
    class: &BTreeMap<&str, String>,
) -> Table {
    let mut columns = vec!["task".to_owned(), "difficulty".into()];
    columns.extend(groups.keys().map(|(m, p)| format!("{m} / {p}")));
    let mut t = Table::new("Per-task outcomes (attempts in order)", columns);
    for task in suite.tasks() {
        if !groups.values().any(|g| g.contains_key(&task.id)) {
            continue;
        }
        let mut row = vec![Cell::text(&task.id), Cell::text(class.get(task.id.as_str()).cloned().unwrap_or_default())];
        row.extend(groups.values().map(|g| g.get(&task.id).map_or(Cell::Missing, |a| Cell::text(marks(a)))));
        t.push(row);
    }
    t.note("✓ the goal was reached, ✗ it was not, · no such attempt, – the task was not run.");
    t
}

fn agreement_table(episodes: &[Episode], k: u32) -> Table {
    let recorded: Vec<&Episode> = episodes.iter().filter(|e| e.recorded.is_some()).collect();
    let mut by_group: BTreeMap<Group, Vec<&Episode>> = BTreeMap::new();
    for e in &recorded {
        by_group.entry((e.model.clone(), e.prompting)).or_default().push(e);
    }
    let mut t = Table::new(
        "mmbt beside the recorded outcomes of the same trees",
        [
            "model".to_owned(),
            "prompting".into(),
            "attempts".into(),
            "BT-valid (mmbt)".into(),
            "loads (mmbt executor)".into(),
            "loads (recorded, ticks ≥ 1)".into(),
            "SR (mmbt)".into(),
            "SR (recorded)".into(),
            pass_header(k, "mmbt"),
            pass_header(k, "recorded"),
            "same success".into(),
        ],
    );
    for ((model, prompting), es) in &by_group {
        let owned: Vec<Episode> = es.iter().map(|e| (*e).clone()).collect();
        let mine = summarize_tasks(grouped(&owned, ours).values().flat_map(|g| g.values()), k);
        let theirs = summarize_tasks(
            grouped(&owned, |e| e.recorded.map(|r| AttemptOutcome { success: r.success, bt_valid: r.loaded }))
                .values()
                .flat_map(|g| g.values()),
            k,
        );
        let mut loads = Ratio::default();
        let mut same = Ratio::default();
        for e in es {
            loads.add(e.loads);
            same.add(e.recorded.is_some_and(|r| r.success == e.success));
        }
        t.push([
            Cell::text(model),
            Cell::text(prompting.to_string()),
            Cell::Int(es.len()),
            Cell::Ratio(mine.bt_valid),
            Cell::Ratio(loads),
            Cell::Ratio(theirs.bt_valid),
            Cell::Ratio(mine.sr),
            Cell::Ratio(theirs.sr),
            Cell::Ratio(mine.pass_any),
            Cell::Ratio(theirs.pass_any),
            Cell::Ratio(same),
        ]);
    }
    t.note("Only attempts whose line carries a recorded `result.success` are counted here.");
    t.note("loads (mmbt executor): bddl-sim's reference executor accepted the tree; loads (recorded): the OmniGibson run ticked it at least once.");
    t
}

fn disagreements(episodes: &[Episode]) -> Table {
    let mut t = Table::new(
        "Attempts whose success differs from the recorded outcome",
        ["task", "model", "prompting", "attempt", "mmbt", "recorded", "mmbt's first failure"],
    );
    let word = |s: bool| if s { "success" } else { "failure" };
    for e in episodes {
        let Some(r) = e.recorded else { continue };
        if r.success != e.success {
            t.push([
                Cell::text(&e.task),
                Cell::text(&e.model),
                Cell::text(e.prompting.to_string()),
                Cell::Int(e.attempt as usize),
                Cell::text(word(e.success)),
                Cell::text(word(r.success)),
                e.failure.as_ref().map_or(Cell::Missing, Cell::text),
            ]);
        }
    }
    if t.rows.is_empty() {
        t.note("None: every attempt has the recorded outcome.");
    }
    t
}

/// Every episode, for `--format json`.
pub fn episodes_json(episodes: &[Episode]) -> Value {
    Value::Array(
        episodes
            .iter()
            .map(|e| {
                json!({
                    "task": e.task, "difficulty": e.difficulty, "model": e.model, "prompting": e.prompting.to_string(),
                    "attempt": e.attempt, "bt_valid": e.bt_valid, "loads": e.loads, "success": e.success,
                    "failure": e.failure, "recorded_success": e.recorded.map(|r| r.success),
                    "recorded_loads": e.recorded.map(|r| r.loaded), "time": e.time,
                })
            })
            .collect(),
    )
}

/// An episode back from [`episodes_json`] (`bt-eval merge`); the message names what is wrong.
pub fn episode_from_json(value: &Value) -> Result<Episode, String> {
    let field = |name: &str| value.get(name).ok_or_else(|| format!("no `{name}`"));
    let text = |name: &str| field(name)?.as_str().map(str::to_owned).ok_or_else(|| format!("`{name}` is not a string"));
    let flag = |name: &str| field(name)?.as_bool().ok_or_else(|| format!("`{name}` is not true or false"));
    let optional_flag = |name: &str| match value.get(name) {
        None | Some(Value::Null) => Ok(None),
        Some(v) => v.as_bool().map(Some).ok_or_else(|| format!("`{name}` is not true, false or null")),
    };
    let prompting = text("prompting")?;
    let recorded = match (optional_flag("recorded_success")?, optional_flag("recorded_loads")?) {
        (Some(success), Some(loaded)) => Some(Recorded { success, loaded }),
        (None, None) => None,
        _ => return Err("`recorded_success` and `recorded_loads` must both be set or both null".into()),
    };
    Ok(Episode {
        task: text("task")?,
        difficulty: serde_json::from_value(field("difficulty")?.clone())
            .map_err(|_| "`difficulty` is not low, medium or high".to_owned())?,
        model: text("model")?,
        prompting: Prompting::parse(&prompting).ok_or_else(|| format!("unknown prompting `{prompting}`"))?,
        attempt: field("attempt")?
            .as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .filter(|&n| n >= 1)
            .ok_or("`attempt` is not a number from 1")?,
        bt_valid: flag("bt_valid")?,
        loads: flag("loads")?,
        success: flag("success")?,
        failure: match value.get("failure") {
            None | Some(Value::Null) => None,
            Some(Value::String(s)) => Some(s.clone()),
            Some(_) => return Err("`failure` is not a string or null".into()),
        },
        recorded,
        time: match value.get("time") {
            None | Some(Value::Null) => None,
            Some(v) => Some(v.as_f64().ok_or("`time` is not a number")?),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_survive_json() {
        let episodes = [
            Episode {
                task: "00_turning_on_radio".into(),
                difficulty: Difficulty::Low,
                model: "m".into(),
                prompting: Prompting::ZeroShot,
                attempt: 2,
                bt_valid: true,
                loads: false,
                success: false,
                failure: Some("does not load: x".into()),
                recorded: Some(Recorded { success: true, loaded: false }),
                time: Some(0.1 + 0.2),
            },
            Episode {
                task: "t".into(),
                difficulty: Difficulty::High,
                model: "n".into(),
                prompting: Prompting::Cot,
                attempt: 1,
                bt_valid: false,
                loads: true,
                success: true,
                failure: None,
                recorded: None,
                time: None,
            },
        ];
        let json = serde_json::to_string(&episodes_json(&episodes)).expect("JSON");
        let back: Vec<Value> = serde_json::from_str(&json).expect("JSON");
        for (e, v) in episodes.iter().zip(&back) {
            let got = episode_from_json(v).expect("an episode");
            assert_eq!(format!("{got:?}"), format!("{e:?}"));
        }
        let mut bad = back[1].clone();
        bad["attempt"] = serde_json::json!(0);
        assert_eq!(episode_from_json(&bad).unwrap_err(), "`attempt` is not a number from 1");
        bad["recorded_success"] = serde_json::json!(true);
        assert!(episode_from_json(&bad).unwrap_err().contains("both be set"));
    }
}
