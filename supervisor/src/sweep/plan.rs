//! Reading a sweep file and checking every combination it stands for.

use crate::cli::UsageError;
use fjstack_contract::{Config, Controller, Profile};
use std::path::{Path, PathBuf};

/// One share of a sweep: the `index`-th (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which share, 1..=count.
    pub index: usize,
    /// How many shares.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("shard '{s}': expected I/N with 1 <= I <= N");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl Shard {
    /// Whether combination `i` (0-based) belongs to this share: every count-th one.
    pub fn holds(&self, i: usize) -> bool {
        i % self.count == self.index - 1
    }
}

/// One combination of the varied values, checked.
#[derive(Debug, Clone)]
pub struct Combination {
    /// Its index in the full cross product (0-based).
    pub index: usize,
    /// The varied keys' values, in the order of [`SweepPlan::keys`].
    pub values: Vec<toml::Value>,
    /// Its cases: controller and configuration (with the case's stiffness).
    pub cases: Vec<(Controller, Config)>,
}

/// A checked sweep.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The sweep file (as given).
    pub file: String,
    /// The profile the file is laid over.
    pub profile: Profile,
    /// The varied keys, dotted, in sorted order.
    pub keys: Vec<String>,
    /// Controllers of every combination.
    pub controllers: Vec<Controller>,
    /// Stiffnesses of every combination (Nm/rad).
    pub stiffnesses: Vec<f64>,
    /// Size of the full cross product.
    pub total: usize,
    /// The combinations this run takes (all, or a shard's).
    pub combinations: Vec<Combination>,
    /// The share, if one.
    pub shard: Option<Shard>,
}

fn usage(m: impl Into<String>) -> UsageError {
    UsageError::Option(m.into())
}

/// Sets dotted `key` to `value` in `table`, making the tables on the way.
fn set(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().filter(|p| !p.is_empty()).ok_or("empty key")?;
    let mut t = table;
    for p in parts {
        let entry = t
            .entry(p.to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("'{p}' is not a table"))?;
    }
    t.insert(last.to_owned(), value);
    Ok(())
}

/// The value written as a person reads it in a summary (`plant.inductance = 0.006`).
pub fn describe(keys: &[String], values: &[toml::Value]) -> String {
    keys.iter()
        .zip(values)
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Reads and checks sweep file `file` laid over `profile` (else the base's own `profile`,
/// else `default`); a share only if `shard`. Nothing runs and nothing is written.
pub fn plan(
    file: &Path,
    profile: Option<Profile>,
    shard: Option<Shard>,
) -> Result<SweepPlan, UsageError> {
    let name = file.display().to_string();
    let text = std::fs::read_to_string(file).map_err(|source| UsageError::Read {
        path: name.clone(),
        source,
    })?;
    let doc: toml::Table =
        toml::from_str(&text).map_err(|e| usage(format!("{name}: {}", e.message().trim())))?;
    for k in doc.keys() {
        if !["base", "vary", "cases"].contains(&k.as_str()) {
            return Err(usage(format!(
                "{name}: unknown table '{k}' (expected base, vary, cases)"
            )));
        }
    }
    let table = |k: &str| -> Result<toml::Table, UsageError> {
        match doc.get(k) {
            None => Ok(toml::Table::new()),
            Some(toml::Value::Table(t)) => Ok(t.clone()),
            Some(_) => Err(usage(format!("{name}: '{k}' must be a table"))),
        }
    };
    let (base, vary, cases) = (table("base")?, table("vary")?, table("cases")?);
    // The varied keys, each a non-empty list.
    let mut keys = Vec::new();
    let mut lists = Vec::new();
    for (k, v) in &vary {
        let list = v
            .as_array()
            .ok_or_else(|| usage(format!("{name}: vary key {k}: a list of values expected")))?;
        if list.is_empty() {
            return Err(usage(format!("{name}: vary key {k}: empty list")));
        }
        keys.push(k.clone());
        lists.push(list.clone());
    }
    let controllers = match cases.get("controller") {
        None => vec![Controller::Spa, Controller::Erf, Controller::Sme],
        Some(v) => v
            .as_array()
            .filter(|a| !a.is_empty())
            .ok_or_else(|| {
                usage(format!(
                    "{name}: cases.controller: a non-empty list expected"
                ))
            })?
            .iter()
            .map(|c| {
                c.as_str().and_then(|s| s.parse().ok()).ok_or_else(|| {
                    usage(format!(
                        "{name}: cases.controller: {c} is not spa, erf or sme"
                    ))
                })
            })
            .collect::<Result<_, _>>()?,
    };
    let stiffnesses = match cases.get("stiffness") {
        None => vec![1e4, 1e3],
        Some(v) => v
            .as_array()
            .filter(|a| !a.is_empty())
            .ok_or_else(|| {
                usage(format!(
                    "{name}: cases.stiffness: a non-empty list expected"
                ))
            })?
            .iter()
            .map(|k| {
                k.as_float()
                    .or_else(|| k.as_integer().map(|i| i as f64))
                    .filter(|k| k.is_finite() && *k > 0.0)
                    .ok_or_else(|| {
                        usage(format!(
                            "{name}: cases.stiffness: {k} is not a positive number"
                        ))
                    })
            })
            .collect::<Result<_, _>>()?,
    };
    for k in cases.keys() {
        if k != "controller" && k != "stiffness" {
            return Err(usage(format!("{name}: unknown key cases.{k}")));
        }
    }
    let profile = match profile {
        Some(p) => p,
        None => match base.get("profile") {
            None => Profile::Default,
            Some(v) => v.as_str().and_then(|s| s.parse().ok()).ok_or_else(|| {
                usage(format!("{name}: base.profile: {v} is not default or paper"))
            })?,
        },
    };
    // Each varied key alone over the base first, so that an unknown key is named as such.
    for (k, list) in keys.iter().zip(&lists) {
        let mut t = base.clone();
        set(&mut t, k, list[0].clone()).map_err(|e| usage(format!("{name}: vary key {k}: {e}")))?;
        let text = toml::to_string(&t).expect("a table serialises");
        Config::from_toml(&text, &format!("{name}: vary key {k}"), Some(profile))
            .map_err(|e| usage(e.to_string()))?;
    }
    let total = lists.iter().map(Vec::len).product::<usize>();
    let mut combinations = Vec::new();
    for index in 0..total {
        // Mixed radix over the lists, the last key fastest.
        let mut rest = index;
        let mut values = vec![toml::Value::Boolean(false); keys.len()];
        for j in (0..keys.len()).rev() {
            values[j] = lists[j][rest % lists[j].len()].clone();
            rest /= lists[j].len();
        }
        // Every combination is checked, in every share: a bad one is refused before any runs.
        let what = format!("{name}: combination {index} ({})", describe(&keys, &values));
        let mut t = base.clone();
        for (k, v) in keys.iter().zip(&values) {
            set(&mut t, k, v.clone()).map_err(|e| usage(format!("{what}: {e}")))?;
        }
        let text = toml::to_string(&t).expect("a table serialises");
        let config = Config::from_toml(&text, &what, Some(profile))
            .map_err(|e| usage(format!("{what}: {e}")))?;
        let mut cases = Vec::new();
        for &c in &controllers {
            if let Some(why) = config.refuses(c) {
                return Err(usage(format!("{what}: {why}")));
            }
            for &k in &stiffnesses {
                let cfg = config
                    .with_stiffness(k)
                    .map_err(|e| usage(format!("{what}: {e}")))?;
                cases.push((c, cfg));
            }
        }
        if shard.is_none_or(|s| s.holds(index)) {
            combinations.push(Combination {
                index,
                values,
                cases,
            });
        }
    }
    Ok(SweepPlan {
        file: PathBuf::from(&name)
            .file_name()
            .map_or(name.clone(), |f| f.to_string_lossy().into_owned()),
        profile,
        keys,
        controllers,
        stiffnesses,
        total,
        combinations,
        shard,
    })
}
