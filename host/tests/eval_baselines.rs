//! `tandem eval`'s baselines on configs the trainer accepts but a baseline does not fit: the
//! kinematic map of the robot datasets runs only on the arm's own task and joint columns, read
//! by name, and the IP baselines `ip-task` / `ip-joint` only on a config with that space; each
//! is otherwise skipped with a note in the table and the JSON.

use std::{
    path::Path,
    process::{Command, Output},
};

/// The shipped `ur5` config without its ensemble size (the ensemble is then the training demos,
/// with no random members: a config that only reorders columns then trains the same model),
/// without the LMO (no order sweep) and with 5 basis functions per space: a fast run.
fn ur5_config() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/ur5.toml");
    let text = std::fs::read_to_string(path).expect("configs/ur5.toml");
    let text = text
        .replace("ensemble = 45\n", "")
        .replace("basis = 13\n", "basis = 5\n")
        .replace("basis = 9\n", "basis = 5\n");
    let cut = text.find("[lmo]").expect("ur5.toml has [lmo]");
    text[..cut].to_string()
}

/// The UR5 task space's lines in [`ur5_config`].
const TASK_SPACE: &str = r#"[[space]]
name = "end-effector"
role = "task"
columns = ["ee_x", "ee_y", "ee_z"]
basis = 5
width = 0.01
"#;

/// The UR5 joint space's lines in [`ur5_config`].
const JOINT_SPACE: &str = r#"[[space]]
name = "joints"
role = "joint"
columns = ["q1", "q2", "q3", "q4", "q5", "q6"]
basis = 5
width = 0.04
"#;

/// A temporary folder with `train/` (3 demos) and `test/` (1 demo) of the generated UR5 set.
fn ur5_folders() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut data = tandem_host::datasets::generate_sized("ur5", 2023, 4).unwrap();
    data.test.truncate(1);
    tandem_host::datasets::write_csv(&data, dir.path()).unwrap();
    dir
}

/// `tandem eval` of config `text` on [`ur5_folders`], with `--json out.json`.
fn eval(dir: &Path, text: &str) -> (Output, serde_json::Value) {
    std::fs::write(dir.join("cfg.toml"), text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args([
            "eval", "--config", "cfg.toml", "--train", "train", "--test", "test", "--json",
            "out.json",
        ])
        .current_dir(dir)
        .output()
        .expect("run tandem");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let json = std::fs::read_to_string(dir.join("out.json")).expect("out.json");
    (out, serde_json::from_str(&json).expect("JSON"))
}

fn joint_mae(json: &serde_json::Value, method: &str) -> f64 {
    json["methods"][method]["joint_mae"]
        .as_f64()
        .unwrap_or_else(|| panic!("no joint MAE for {method}: {json}"))
}

#[test]
fn the_kinematic_map_is_skipped_with_a_note_when_the_spaces_do_not_fit_the_arm() {
    let dir = ur5_folders();
    let base = ur5_config();
    assert!(base.contains(TASK_SPACE), "{base}");
    let cases = [
        (
            base.replace(TASK_SPACE, ""),
            "the config has no task space; the UR5 map needs ee_x, ee_y, ee_z",
        ),
        (
            base.replace(r#"["ee_x", "ee_y", "ee_z"]"#, r#"["ee_x", "ee_y"]"#),
            "the task space's columns are ee_x, ee_y; the UR5 map needs ee_x, ee_y, ee_z, in any order",
        ),
        (
            base.replace(
                r#"["q1", "q2", "q3", "q4", "q5", "q6"]"#,
                r#"["q1", "q2", "q3"]"#,
            ),
            "the joint space's columns are q1, q2, q3; the UR5 map needs its 6 joints q1, q2, q3, q4, q5, q6, in any order",
        ),
    ];
    for (text, why) in cases {
        assert_ne!(text, base);
        let (out, json) = eval(dir.path(), &text);
        let table = String::from_utf8_lossy(&out.stdout);
        assert!(
            table.contains(&format!("kinematic    not run: {why}")),
            "{table}"
        );
        assert_eq!(json["skipped"]["kinematic"], why, "{json}");
        assert!(json["methods"].get("kinematic").is_none(), "{json}");
        // The other methods still run.
        assert!(json["methods"]["enkf"]["joint_mae"].is_number(), "{json}");
    }
}

#[test]
fn the_ip_baselines_are_skipped_with_a_note_when_the_config_lacks_their_space() {
    let dir = ur5_folders();
    let base = ur5_config();
    assert!(
        base.contains(TASK_SPACE) && base.contains(JOINT_SPACE),
        "{base}"
    );
    for (space, skipped, run) in [
        (TASK_SPACE, "ip-task", "ip-joint"),
        (JOINT_SPACE, "ip-joint", "ip-task"),
    ] {
        let word = if skipped == "ip-task" {
            "task"
        } else {
            "joint"
        };
        let why = format!(
            "the config has no {word} space (role = \"{word}\") for the IP to infer from the \
             observed spaces"
        );
        let (out, json) = eval(dir.path(), &base.replace(space, ""));
        let table = String::from_utf8_lossy(&out.stdout);
        assert!(
            table.contains(&format!("{skipped:<12} not run: {why}")),
            "{table}"
        );
        assert_eq!(json["skipped"][skipped], why.as_str(), "{json}");
        assert!(json["methods"].get(skipped).is_none(), "{json}");
        // Nor does the fusion run, and it says why (it had left the table without a word).
        let fusion = json["skipped"]["fusion"]
            .as_str()
            .unwrap_or_else(|| panic!("{json}"));
        assert!(
            fusion.contains(&format!("the config has no {word} space")),
            "{fusion}"
        );
        assert!(table.contains("fusion       not run: "), "{table}");
        assert!(json["methods"].get("fusion").is_none(), "{json}");
        // The other IP baseline still runs.
        assert!(json["methods"][run]["phase_mae"].is_number(), "{json}");
    }
}

#[test]
fn the_kinematic_map_reads_task_and_joint_columns_by_name() {
    let dir = ur5_folders();
    let base = ur5_config();
    let (_, json) = eval(dir.path(), &base);
    // Every method runs but the fusion (this config has no LMO, and says so).
    assert!(
        json["skipped"]
            .as_object()
            .is_none_or(|s| s.keys().all(|k| k == "fusion")),
        "{json}"
    );
    let reversed = base
        .replace(
            r#"["q1", "q2", "q3", "q4", "q5", "q6"]"#,
            r#"["q6", "q5", "q4", "q3", "q2", "q1"]"#,
        )
        .replace(r#"["ee_x", "ee_y", "ee_z"]"#, r#"["ee_z", "ee_x", "ee_y"]"#);
    assert_ne!(reversed, base);
    let (_, rev) = eval(dir.path(), &reversed);
    // Reordering the columns of a space reorders its weights and nothing else, so the EnKF
    // trains the same model and every figure is the same up to the rounding of sums taken in
    // another order.
    const TOLERANCE: f64 = 1e-9;
    for method in ["enkf", "kinematic"] {
        let (a, b) = (joint_mae(&json, method), joint_mae(&rev, method));
        assert!(
            (a - b).abs() <= TOLERANCE * a.abs(),
            "{method}: joint MAE {a} in the arm's order, {b} reversed"
        );
    }
}
