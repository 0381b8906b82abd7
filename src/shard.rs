//! `--shard I/N` of a study: every N-th run of its canonical order, so each shard is an even
//! sample of the whole; inside a Slurm array task, the task's shard.

use std::str::FromStr;

/// `--shard I/N`: the runs whose index in the selection (canonical order, from 0) is `I - 1`
/// modulo `N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// I, 1-based.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// The shard of a Slurm array task, from its environment: index `SLURM_ARRAY_TASK_ID -
    /// SLURM_ARRAY_TASK_MIN + 1` of `SLURM_ARRAY_TASK_COUNT` (or `MAX - MIN + 1` where the
    /// count is not set), so `sbatch --array=0-3` or `--array=1-4` runs shards 1/4 .. 4/4.
    /// None outside an array task. An array with a step (`--array=0-9:2`) does not cover its
    /// range and is refused, as is an environment that is not numbers.
    pub fn from_slurm_env(var: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, String> {
        if var("SLURM_ARRAY_TASK_ID").is_none() {
            return Ok(None);
        }
        let num = |name: &str| -> Result<Option<usize>, String> {
            var(name)
                .map(|v| {
                    v.trim().parse::<usize>().map_err(|_| {
                        format!("{name}=`{v}` is not a task number; run the study inside a Slurm array task or give --shard I/N")
                    })
                })
                .transpose()
        };
        let id = num("SLURM_ARRAY_TASK_ID")?.unwrap_or_default();
        let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let max = num("SLURM_ARRAY_TASK_MAX")?;
        if num("SLURM_ARRAY_TASK_STEP")?.is_some_and(|s| s != 1) {
            return Err("SLURM_ARRAY_TASK_STEP is not 1: an array with a step leaves shards out; submit --array=0-(N-1), or give --shard I/N".into());
        }
        let count = match (num("SLURM_ARRAY_TASK_COUNT")?, max) {
            (Some(c), _) => c,
            (None, Some(max)) if max >= min => max - min + 1,
            _ => {
                return Err("SLURM_ARRAY_TASK_ID is set but neither SLURM_ARRAY_TASK_COUNT nor SLURM_ARRAY_TASK_MAX: give --shard I/N".into());
            }
        };
        if id < min || id - min >= count {
            return Err(format!(
                "SLURM_ARRAY_TASK_ID={id} is outside the array's {count} tasks from {min}: give --shard I/N"
            ));
        }
        Ok(Some(Shard {
            index: id - min + 1,
            count,
        }))
    }

    /// A study's shard: `--shard I/N` where given (`flag`), else the Slurm array task's
    /// (this process's environment, [`Shard::from_slurm_env`]), else None (the whole study).
    pub fn of_study(flag: Option<&str>) -> Result<Option<Shard>, String> {
        match flag {
            Some(s) => s.parse().map(Some),
            None => Shard::from_slurm_env(|k| std::env::var(k).ok()),
        }
    }

    /// Whether the run at `i` (0-based, canonical order) belongs to this shard.
    pub fn contains(&self, i: usize) -> bool {
        i % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "--shard `{s}`: expected I/N with 1 <= I <= N (e.g. --shard 2/4 for the second of four shards)"
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || count == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An environment of `vars`.
    fn env_of(vars: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> + use<> {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k: &str| vars.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone())
    }

    #[test]
    fn a_slurm_array_task_is_its_shard() {
        let env = env_of;
        assert_eq!(Shard::from_slurm_env(env(&[])), Ok(None));
        let s = |index, count| Ok(Some(Shard { index, count }));
        // --array=0-3: tasks 0..3 are shards 1/4 .. 4/4; --array=1-4 the same.
        for (id, min, want) in [("0", "0", 1), ("3", "0", 4), ("1", "1", 1), ("4", "1", 4)] {
            let vars = env(&[
                ("SLURM_ARRAY_TASK_ID", id),
                ("SLURM_ARRAY_TASK_MIN", min),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ]);
            assert_eq!(Shard::from_slurm_env(vars), s(want, 4), "{id} from {min}");
        }
        // Without the count (older Slurm): MAX - MIN + 1.
        let no_count = env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
        ]);
        assert_eq!(Shard::from_slurm_env(no_count), s(1, 3));
        for (vars, names) in [
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "one"),
                    ("SLURM_ARRAY_TASK_COUNT", "2"),
                ][..],
                "SLURM_ARRAY_TASK_ID",
            ),
            (
                &[("SLURM_ARRAY_TASK_ID", "2")][..],
                "SLURM_ARRAY_TASK_COUNT",
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "2"),
                    ("SLURM_ARRAY_TASK_COUNT", "5"),
                    ("SLURM_ARRAY_TASK_STEP", "2"),
                ][..],
                "SLURM_ARRAY_TASK_STEP",
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "4"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                ][..],
                "outside",
            ),
        ] {
            let e = Shard::from_slurm_env(env(vars)).unwrap_err();
            assert!(e.contains(names) && e.contains("--shard"), "{e}");
        }
    }
}
