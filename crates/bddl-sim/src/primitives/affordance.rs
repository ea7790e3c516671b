//! What an object affords, by its category's lemma (`electric_refrigerator.n.01` →
//! `electric_refrigerator`) and by what its world state says (an object whose `open` state the
//! problem mentions is openable, one that holds something is a container, …).
//!
//! A list entry matches a lemma that equals it or ends with `_` + entry (`cabinet` matches
//! `bottom_cabinet`, `refrigerator` matches `electric_refrigerator`, `car` does not match `cart`);
//! [`Affordances::fixed`] matches exactly (so `tree` is not `christmas_tree`).

use crate::grounding::lemma;
use crate::world::{Fact, ObjId, Pred, World};
use serde::{Deserialize, Serialize};

/// Category lists (lemmas) per affordance; the defaults are what OmniGibson's recorded runs allowed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Affordances {
    /// OPEN / CLOSE targets (BDDL `openable`; not toy_box, packing_box, sack, container, bottle,
    /// ashcan).
    pub openable: Vec<String>,
    /// TOGGLE_* targets.
    pub toggleable: Vec<String>,
    /// PLACE_INSIDE targets (a fillable volume).
    pub containers: Vec<String>,
    /// Fixed scene objects that cannot be picked up (exact lemma match).
    pub fixed: Vec<String>,
    /// What a dropped object lands on.
    pub floors: Vec<String>,
    /// Objects that can be soaked (SOAK_*).
    pub absorbent: Vec<String>,
    /// Particle removers (WIPE tools).
    pub cleaners: Vec<String>,
    /// Slicers (CUT tools).
    pub slicers: Vec<String>,
    /// Sliceable or diceable objects (also: any with `half__` / `diced__` parts in the problem).
    pub sliceable: Vec<String>,
    /// Heat sources with explicit heating elements (PLACE_NEAR_HEATING_ELEMENT).
    pub heating: Vec<String>,
}

fn list(items: &[&str]) -> Vec<String> {
    items.iter().map(|s| (*s).to_owned()).collect()
}

impl Default for Affordances {
    fn default() -> Self {
        Affordances {
            openable: list(&[
                "cabinet",
                "refrigerator",
                "fridge",
                "car",
                "toolbox",
                "door",
                "drawer",
                "oven",
                "microwave",
                "dishwasher",
                "washer",
                "dryer",
                "wardrobe",
                "hinged_jar",
                "laptop",
            ]),
            toggleable: list(&[
                "radio_receiver",
                "radio",
                "sink",
                "digital_camera",
                "camera",
                "flashlight",
                "lamp",
                "light",
                "television",
                "stove",
                "oven",
                "microwave",
                "toaster",
                "coffee_maker",
                "blender",
                "dishwasher",
                "washer",
                "dryer",
                "computer",
                "laptop",
                "fan",
                "heater",
            ]),
            containers: list(&[
                "ashcan",
                "cabinet",
                "refrigerator",
                "fridge",
                "car",
                "toolbox",
                "toy_box",
                "packing_box",
                "sack",
                "bag",
                "wicker_basket",
                "basket",
                "storage_container",
                "container",
                "plate",
                "caldron",
                "cauldron",
                "sink",
                "box",
                "bin",
                "bucket",
                "bowl",
                "drawer",
                "crate",
                "carton",
                "hamper",
                "pot",
                "jar",
            ]),
            fixed: list(&["floor", "lawn", "tree", "wall", "ceiling", "driveway"]),
            floors: list(&["floor", "lawn", "driveway", "ground"]),
            absorbent: list(&["rag", "sponge", "towel", "dishtowel", "washcloth", "cloth", "dishrag", "mop"]),
            cleaners: list(&[
                "rag",
                "sponge",
                "towel",
                "dishtowel",
                "washcloth",
                "cloth",
                "dishrag",
                "brush",
                "broom",
                "mop",
                "duster",
                "scraper",
            ]),
            slicers: list(&["knife", "cleaver", "scissors", "saw", "razor"]),
            sliceable: list(&[
                "apple",
                "orange",
                "lemon",
                "lime",
                "tomato",
                "bread",
                "cake",
                "pizza",
                "carrot",
                "onion",
                "potato",
                "cucumber",
                "melon",
                "watermelon",
                "sausage",
                "bratwurst",
                "steak",
                "cheese",
                "pie",
                "banana",
                "peach",
                "pear",
                "mango",
                "avocado",
                "pepper",
                "zucchini",
            ]),
            heating: list(&["stove", "burner", "griddle", "hot_plate", "grill", "range"]),
        }
    }
}

/// Whether `lemma` equals an entry of `entries` or ends with `_` + entry.
pub fn matches(entries: &[String], lemma: &str) -> bool {
    entries.iter().any(|e| {
        lemma == e
            || (lemma.len() > e.len() && lemma.ends_with(e.as_str()) && lemma[..lemma.len() - e.len()].ends_with('_'))
    })
}

/// The lemma of `obj`'s category.
pub fn lemma_of(world: &World, obj: ObjId) -> String {
    lemma(world.category(obj))
}

/// Whether the problem's `:init` states `pred obj` either way, or it holds now.
fn mentioned(world: &World, pred: Pred, obj: ObjId) -> bool {
    let fact = Fact::Unary(pred, obj);
    world.holds(&fact) || world.negated_init().contains(&fact)
}

impl Affordances {
    /// OPEN / CLOSE work on `obj`.
    pub fn openable(&self, world: &World, obj: ObjId) -> bool {
        matches(&self.openable, &lemma_of(world, obj)) || mentioned(world, Pred::OPEN, obj)
    }

    /// TOGGLE_* work on `obj`.
    pub fn toggleable(&self, world: &World, obj: ObjId) -> bool {
        matches(&self.toggleable, &lemma_of(world, obj)) || mentioned(world, Pred::TOGGLED_ON, obj)
    }

    /// `obj` has a fillable volume (listed, or something is directly inside it now).
    pub fn container(&self, world: &World, obj: ObjId) -> bool {
        matches(&self.containers, &lemma_of(world, obj)) || world.instances().any(|o| world.container(o) == Some(obj))
    }

    /// `obj` is a fixed scene object.
    pub fn fixed(&self, world: &World, obj: ObjId) -> bool {
        let l = lemma_of(world, obj);
        self.fixed.contains(&l)
    }

    /// `obj` is a floor-like surface.
    pub fn floor(&self, world: &World, obj: ObjId) -> bool {
        matches(&self.floors, &lemma_of(world, obj))
    }

    /// `obj` can soak up a fluid.
    pub fn absorbent(&self, world: &World, obj: ObjId) -> bool {
        matches(&self.absorbent, &lemma_of(world, obj))
    }

    /// `obj` is a particle remover.
    pub fn cleaner(&self, world: &World, obj: ObjId) -> bool {
        matches(&self.cleaners, &lemma_of(world, obj))
    }

    /// `obj` can cut.
    pub fn slicer(&self, world: &World, obj: ObjId) -> bool {
        matches(&self.slicers, &lemma_of(world, obj))
    }

    /// `obj` is listed as sliceable (CUT also accepts an object with `future` `half__` / `diced__` parts).
    pub fn sliceable(&self, world: &World, obj: ObjId) -> bool {
        matches(&self.sliceable, &lemma_of(world, obj))
    }

    /// `obj` is a heat source with heating elements.
    pub fn heating(&self, world: &World, obj: ObjId) -> bool {
        matches(&self.heating, &lemma_of(world, obj))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suffix_matching_respects_word_boundaries() {
        let l = list(&["cabinet", "car", "refrigerator"]);
        assert!(matches(&l, "cabinet"));
        assert!(matches(&l, "bottom_cabinet"));
        assert!(matches(&l, "electric_refrigerator"));
        assert!(!matches(&l, "cart"));
        assert!(!matches(&l, "scar"));
        assert!(!matches(&l, "shopping_cart"));
        assert!(!matches(&l, ""));
    }

    #[test]
    fn state_mentions_make_objects_openable_and_containers() {
        let p = crate::bddl::parse_problem(
            "(define (problem t) (:domain omnigibson)
             (:objects widget.n.01_1 widget.n.01_2 - widget.n.01 gizmo.n.01_1 - gizmo.n.01 tree.n.01_1 - tree.n.01
                       christmas_tree.n.05_1 - christmas_tree.n.05)
             (:init (not (open widget.n.01_1)) (inside gizmo.n.01_1 widget.n.01_2)) (:goal (and)))",
        )
        .expect("parses");
        let w = World::from_problem(&p).expect("builds");
        let a = Affordances::default();
        let id = |n: &str| w.object(n).expect("declared");
        assert!(a.openable(&w, id("widget.n.01_1")));
        assert!(!a.openable(&w, id("widget.n.01_2")));
        assert!(a.container(&w, id("widget.n.01_2")));
        assert!(!a.container(&w, id("gizmo.n.01_1")));
        assert!(a.fixed(&w, id("tree.n.01_1")));
        assert!(!a.fixed(&w, id("christmas_tree.n.05_1")));
    }
}
