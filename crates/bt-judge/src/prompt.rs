//! What the model is asked and what its answer may use: the user text, the allowed actions and
//! conditions, and the objects. Built from bt-core's student prompt (an instruction and lists), from
//! a benchmark task's own prompt (bddl-sim's suite), or from raw text; every list is checked against
//! the primitive library before a model is touched.

use bddl_sim::benchmark::{Suite, Task};
use bt_core::allowed::{check_object_name, check_primitive};
use bt_core::library::PrimitiveLibrary;
use bt_core::prompt::{Signature, episode_prompt, student_user_text};
use bt_core::{NodeKind, Registry};
use bt_validate::{Options, Validator};

use crate::error::{JudgeError, Result};
use crate::prompting::Prompting;

/// One prompt and the lists its answer is checked (and, when constrained, generated) against.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PromptSpec {
    /// The user message text.
    pub user_text: String,
    /// Allowed Action primitives; empty only for [`PromptSpec::raw`].
    pub actions: Vec<String>,
    /// Allowed Condition primitives.
    pub conditions: Vec<String>,
    /// Objects an `obj` may name; empty: any name.
    pub objects: Vec<String>,
    /// Whether `name_N` counts as listed for a listed `name` (the benchmark prompts ask for
    /// numbered suffixes).
    pub numbered_instances: bool,
    /// Actions the prompt writes with a signature the library lacks, as written: the synonyms
    /// (`GRAB(obj)`) and two-parameter forms (`PLACE_ON_TOP(obj, surface)`) of lexical
    /// augmentation. A constrained answer writes them with exactly these parameters.
    pub declared: Vec<Signature>,
    /// Whether the answer can be grammar-constrained: every condition is a library primitive
    /// written as the library writes it, and every action is one too or a well-formed
    /// [`PromptSpec::declared`] signature.
    pub constrainable: bool,
}

impl PromptSpec {
    /// The student prompt the models are fine-tuned on (bt-core's system prompt, `Instruction:`,
    /// `Allowed Actions:`, optional `Allowed Conditions:`). Errors on an empty instruction, an
    /// empty action list, a name that is not an action (or condition) of PAL v1, and an object
    /// name that cannot appear as an `obj` value.
    pub fn student(instruction: &str, actions: &[String], conditions: &[String], objects: &[String]) -> Result<Self> {
        if instruction.trim().is_empty() {
            return Err(JudgeError::BadRequest("the instruction is empty".into()));
        }
        let clean =
            |list: &[String]| list.iter().map(|s| s.trim().to_owned()).filter(|s| !s.is_empty()).collect::<Vec<_>>();
        let (actions, conditions, objects) = (clean(actions), clean(conditions), clean(objects));
        let library = PrimitiveLibrary::pal_v1();
        let action_ids: Vec<&str> = actions.iter().map(String::as_str).collect();
        let condition_ids: Vec<&str> = conditions.iter().map(String::as_str).collect();
        let user_text = student_user_text(&episode_prompt(&library, instruction.trim(), &action_ids, &condition_ids));
        let spec = PromptSpec {
            user_text,
            actions,
            conditions,
            objects,
            numbered_instances: false,
            declared: Vec::new(),
            constrainable: true,
        };
        spec.check()?;
        Ok(spec)
    }

    /// An episode prompt as the paper's records write it (`Instruction:`, `Allowed Actions:
    /// [ID(params), …]`, optional `Allowed Conditions: […]` and `* Constraints:` lines), sent
    /// verbatim after the student system prompt, exactly as in training. The allowed lists are
    /// read from the text; an action written other than as the library writes it is
    /// [`PromptSpec::declared`]. A prompt that cannot be constrained (see
    /// [`PromptSpec::constrainable`]) is still answered and checked against its own lists.
    pub fn episode(text: &str, objects: &[String]) -> Result<Self> {
        let list = |prefix: &str| -> Vec<Signature> {
            text.lines()
                .find_map(|line| line.trim_end().strip_prefix(prefix)?.strip_suffix(']'))
                .map(Signature::parse_list)
                .unwrap_or_default()
        };
        let (actions, conditions) = (list("Allowed Actions: ["), list("Allowed Conditions: ["));
        if actions.is_empty() {
            return Err(JudgeError::BadRequest("the episode prompt has no `Allowed Actions: [...]` line".into()));
        }
        let library = PrimitiveLibrary::pal_v1();
        let declared: Vec<Signature> = actions.iter().filter(|s| !s.is_library_action(&library)).cloned().collect();
        let library_conditions =
            conditions.iter().all(|s| library.conditions.contains_key(&s.id) && s.params.is_none());
        let constrainable = library_conditions && declared.iter().all(|s| s.check().is_ok());
        let ids = |signatures: Vec<Signature>| signatures.into_iter().map(|s| s.id).collect();
        let spec = PromptSpec {
            user_text: student_user_text(text),
            actions: ids(actions),
            conditions: ids(conditions),
            objects: objects.iter().map(|s| s.trim().to_owned()).filter(|s| !s.is_empty()).collect(),
            numbered_instances: false,
            declared,
            constrainable,
        };
        if constrainable && spec.declared.is_empty() {
            spec.check()?;
        }
        Ok(spec)
    }

    /// A benchmark task's own prompt (rooms, instruction, allowed actions, available objects and,
    /// for `cot`, the workflow hint), with its lists from the task definition.
    pub fn benchmark(task: &Task, prompt: Prompting) -> Result<Self> {
        let (text, info) = match prompt {
            Prompting::Cot => (task.prompt_cot, &task.info.prompts.cot),
            Prompting::ZeroShot => (task.prompt_zs, &task.info.prompts.zs),
        };
        let spec = PromptSpec {
            user_text: text.trim_end().to_owned(),
            actions: info.allowed_actions.clone(),
            conditions: Vec::new(),
            objects: info.available_objects.clone(),
            numbered_instances: text.contains("numbered suffixes"),
            declared: Vec::new(),
            constrainable: true,
        };
        spec.check()?;
        Ok(spec)
    }

    /// Raw text as the user message: no lists, nothing to conform to, never constrained.
    pub fn raw(text: &str) -> Self {
        PromptSpec {
            user_text: text.to_owned(),
            actions: Vec::new(),
            conditions: Vec::new(),
            objects: Vec::new(),
            numbered_instances: false,
            declared: Vec::new(),
            constrainable: false,
        }
    }

    /// Whether this is a [`PromptSpec::raw`] prompt.
    pub fn is_raw(&self) -> bool {
        self.actions.is_empty()
    }

    /// The validator for answers to this prompt: PAL v1 with the allowed lists (no list for a raw
    /// prompt).
    pub fn validator(&self) -> Validator {
        let allowed_actions = (!self.is_raw()).then(|| self.actions.iter().cloned().collect());
        let allowed_conditions = (!self.conditions.is_empty()).then(|| self.conditions.iter().cloned().collect());
        Validator::new(Registry::pal_v1(), Options { allowed_actions, allowed_conditions })
    }

    /// Whether `name` is one of the objects (or a numbered instance of one, when allowed); any
    /// name is listed when there is no list.
    pub fn lists_object(&self, name: &str) -> bool {
        if self.objects.is_empty() || self.objects.iter().any(|o| o == name) {
            return true;
        }
        if !self.numbered_instances {
            return false;
        }
        match name.rsplit_once('_') {
            Some((base, n)) => {
                matches!(n.parse::<u32>(), Ok(1..=99)) && !n.starts_with('0') && self.objects.iter().any(|o| o == base)
            }
            None => false,
        }
    }

    /// Checks the lists against PAL v1: at least one action, every action and condition a
    /// primitive of its kind, every object a valid `obj` value.
    fn check(&self) -> Result<()> {
        if self.actions.is_empty() {
            return Err(JudgeError::BadRequest(
                "the allowed action list is empty: give at least one action, e.g. NAVIGATE_TO,GRASP,RELEASE".into(),
            ));
        }
        let registry = Registry::pal_v1();
        let primitives = self.actions.iter().map(|a| (a, NodeKind::Action));
        for (name, kind) in primitives.chain(self.conditions.iter().map(|c| (c, NodeKind::Condition))) {
            check_primitive(&registry, name, kind).map_err(|e| JudgeError::BadRequest(e.to_string()))?;
        }
        for name in &self.objects {
            check_object_name(name).map_err(|e| JudgeError::BadRequest(e.to_string()))?;
        }
        Ok(())
    }
}

/// The suite task named `name` (id, activity or number); an unknown name is an error listing every
/// known task.
pub fn find_task<'a>(suite: &'a Suite, name: &str) -> Result<&'a Task> {
    suite.task(name).map_err(|e| {
        let known: Vec<&str> = suite.tasks().iter().map(|t| t.id.as_str()).collect();
        JudgeError::BadRequest(format!("{e}; known tasks: {}", known.join(", ")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(items: &[&str]) -> Vec<String> {
        items.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn student_prompt_checks_its_lists() {
        let spec = PromptSpec::student(
            "put the cup in the sink",
            &strings(&["NAVIGATE_TO", "GRASP"]),
            &[],
            &strings(&["cup"]),
        )
        .unwrap();
        assert!(spec.user_text.ends_with("Allowed Actions: [NAVIGATE_TO(obj), GRASP(obj)]"), "{}", spec.user_text);
        let empty = PromptSpec::student("x", &strings(&[" "]), &[], &[]).unwrap_err();
        assert!(empty.to_string().contains("action list is empty"), "{empty}");
        let unknown = PromptSpec::student("x", &strings(&["FLY"]), &[], &[]).unwrap_err();
        assert!(unknown.to_string().contains("'FLY' is not in the primitive library"), "{unknown}");
        let bad = PromptSpec::student("x", &strings(&["GRASP"]), &[], &strings(&["the cup"])).unwrap_err();
        assert!(bad.to_string().contains("object name \"the cup\" is invalid"), "{bad}");
        assert!(PromptSpec::student("  ", &strings(&["GRASP"]), &[], &[]).is_err());
    }

    #[test]
    fn episode_prompts_are_sent_verbatim_and_constrained_when_the_library_has_their_lists() {
        let text = "Instruction: pick the cup. Retry grasping.\nAllowed Actions: [NAVIGATE_TO(obj), GRASP(obj)]\nAllowed Conditions: [IS_VISIBLE]\n* Constraints: Robustness: retry the grasp.\n";
        let spec = PromptSpec::episode(text, &[]).unwrap();
        assert_eq!(spec.user_text, student_user_text(text));
        assert!(spec.user_text.ends_with("* Constraints: Robustness: retry the grasp."), "{}", spec.user_text);
        assert_eq!(
            (spec.actions.clone(), spec.conditions.clone()),
            (strings(&["NAVIGATE_TO", "GRASP"]), strings(&["IS_VISIBLE"]))
        );
        assert!(spec.constrainable && spec.declared.is_empty());
        // Lexical augmentation: a synonym and a two-parameter placement.
        let lexical = "Instruction: put the cup on the table\nAllowed Actions: [GRAB(obj), PLACE_ON_TOP(obj, surface), RELEASE()]\n";
        let spec = PromptSpec::episode(lexical, &[]).unwrap();
        assert_eq!(spec.actions, strings(&["GRAB", "PLACE_ON_TOP", "RELEASE"]));
        let declared: Vec<String> = spec.declared.iter().map(ToString::to_string).collect();
        assert_eq!(declared, ["GRAB(obj)", "PLACE_ON_TOP(obj, surface)"]);
        assert!(spec.constrainable);
        // A synonym written with the library's one-parameter form is declared too.
        let synonym = "Instruction: insert the peg\nAllowed Actions: [GO_TO(obj), INSERT_INTO(obj)]\n";
        let spec = PromptSpec::episode(synonym, &[]).unwrap();
        assert_eq!(spec.declared.len(), 2);
        assert!(spec.constrainable);
        // A declared signature no tree can be written from is answered unconstrained.
        let garbled = "Instruction: x\nAllowed Actions: [GRASP(obj), <Action ID=\"GRASP\" obj=\"cup\"/>]\n";
        assert!(!PromptSpec::episode(garbled, &[]).unwrap().constrainable);
        // A condition written with a parameter is not the training form.
        let odd = "Instruction: x\nAllowed Actions: [GRASP(obj)]\nAllowed Conditions: [IS_VISIBLE(obj)]\n";
        assert!(!PromptSpec::episode(odd, &[]).unwrap().constrainable);
        let none = PromptSpec::episode("Instruction: x\n", &[]).unwrap_err().to_string();
        assert!(none.contains("no `Allowed Actions"), "{none}");
    }

    #[test]
    fn benchmark_prompt_and_numbered_instances() {
        let suite = Suite::behavior1k().unwrap();
        let task = find_task(&suite, "picking_up_trash").unwrap();
        let spec = PromptSpec::benchmark(task, Prompting::Cot).unwrap();
        assert!(spec.user_text.contains("Workflow:"));
        assert_eq!(spec.actions, strings(&["NAVIGATE_TO", "GRASP", "PLACE_INSIDE"]));
        assert!(spec.numbered_instances);
        assert!(spec.lists_object("ashcan") && spec.lists_object("ashcan_2") && spec.lists_object("can_of_soda_3"));
        assert!(!spec.lists_object("ashcan_0") && !spec.lists_object("ashcan_100") && !spec.lists_object("sink"));
        let zs = PromptSpec::benchmark(task, Prompting::ZeroShot).unwrap();
        assert!(!zs.user_text.contains("Workflow:"));
        let err = find_task(&suite, "no_such_task").unwrap_err().to_string();
        assert!(err.contains("known tasks: 00_turning_on_radio, 01_picking_up_trash"), "{err}");
    }
}
