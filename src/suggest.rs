//! The names closest to a misspelt one, for the "did you mean" end of a message that
//! refuses a name (a parameter, a key, a keyword). The rule is Python's
//! `difflib.get_close_matches(given, names, n=3, cutoff=0.6)` with case ignored, computed
//! the same way (Ratcliff-Obershelp matching over characters), so that the core's messages
//! and the Python layer's (`smpc_rs._args.did_you_mean`, which calls [`closest`]) suggest
//! the same names.

use std::collections::HashMap;

/// At most this many names are suggested.
const MOST: usize = 3;
/// A name is suggested when its similarity ratio is at least this.
const CUTOFF: f64 = 0.6;

/// The `names` closest to `given` (at most three, the closest first, case ignored: `k`
/// finds `K`); empty when none is close. Names that differ only in case are suggested
/// together, in the order given.
pub fn closest<'a, S: AsRef<str>>(given: &str, names: &'a [S]) -> Vec<&'a str> {
    // The names by their lower-case form, in order of first appearance.
    let mut folded: Vec<(String, Vec<&'a str>)> = Vec::new();
    for name in names {
        let name = name.as_ref();
        let key = name.to_lowercase();
        match folded.iter_mut().find(|(k, _)| *k == key) {
            Some((_, same)) => same.push(name),
            None => folded.push((key, vec![name])),
        }
    }
    let word: Vec<char> = given.to_lowercase().chars().collect();
    let matcher = Matcher::new(&word);
    let mut scored: Vec<(f64, &str, &[&'a str])> = folded
        .iter()
        .filter_map(|(key, same)| {
            let a: Vec<char> = key.chars().collect();
            let ratio = matcher.ratio(&a);
            (ratio >= CUTOFF).then_some((ratio, key.as_str(), same.as_slice()))
        })
        .collect();
    // Highest ratio first; equal ratios by the larger name first (as `heapq.nlargest`
    // orders the `(ratio, name)` pairs).
    scored.sort_by(|x, y| y.0.total_cmp(&x.0).then_with(|| y.1.cmp(x.1)));
    scored
        .into_iter()
        .take(MOST)
        .flat_map(|(_, _, same)| same.iter().copied())
        .take(MOST)
        .collect()
}

/// `"; did you mean 'gamma'?"` (or `'a' or 'b'`) for the end of a message refusing `given`;
/// `""` when no name is close.
pub fn did_you_mean<S: AsRef<str>>(given: &str, names: &[S]) -> String {
    let close = closest(given, names);
    if close.is_empty() {
        return String::new();
    }
    let quoted: Vec<String> = close.iter().map(|n| format!("'{n}'")).collect();
    format!("; did you mean {}?", quoted.join(" or "))
}

/// [`did_you_mean`] among the names of a comma-separated list (`"ts, T, K, alpha"`), as
/// the core's messages list them.
pub(crate) fn did_you_mean_listed(given: &str, listed: &str) -> String {
    let names: Vec<&str> = listed.split(", ").filter(|n| !n.is_empty()).collect();
    did_you_mean(given, &names)
}

/// `difflib.SequenceMatcher` with the misspelt word as its second sequence `b`.
struct Matcher<'w> {
    b: &'w [char],
    /// Where each character occurs in `b`, ascending; without the "popular" characters
    /// (more than 1 % of a `b` of 200 or more), as difflib's `autojunk` drops them.
    b2j: HashMap<char, Vec<usize>>,
}

impl<'w> Matcher<'w> {
    fn new(b: &'w [char]) -> Self {
        let mut b2j: HashMap<char, Vec<usize>> = HashMap::new();
        for (j, &c) in b.iter().enumerate() {
            b2j.entry(c).or_default().push(j);
        }
        if b.len() >= 200 {
            let most = b.len() / 100 + 1;
            b2j.retain(|_, at| at.len() <= most);
        }
        Matcher { b, b2j }
    }

    /// `2 M / (len(a) + len(b))`, `M` the characters in matching blocks (1 for two empty
    /// sequences).
    fn ratio(&self, a: &[char]) -> f64 {
        let total = a.len() + self.b.len();
        if total == 0 {
            return 1.0;
        }
        let mut matched = 0;
        let mut pending = vec![(0, a.len(), 0, self.b.len())];
        while let Some((alo, ahi, blo, bhi)) = pending.pop() {
            let (i, j, k) = self.longest_match(a, alo, ahi, blo, bhi);
            if k > 0 {
                matched += k;
                if alo < i && blo < j {
                    pending.push((alo, i, blo, j));
                }
                if i + k < ahi && j + k < bhi {
                    pending.push((i + k, ahi, j + k, bhi));
                }
            }
        }
        2.0 * matched as f64 / total as f64
    }

    /// The longest block `a[i..i+k] == b[j..j+k]` in `a[alo..ahi]`, `b[blo..bhi]` (the
    /// first such, then grown over popular characters), as `find_longest_match`.
    fn longest_match(
        &self,
        a: &[char],
        alo: usize,
        ahi: usize,
        blo: usize,
        bhi: usize,
    ) -> (usize, usize, usize) {
        let b = self.b;
        let (mut besti, mut bestj, mut best) = (alo, blo, 0);
        // Length of the match ending at (i - 1, j), by j.
        let mut ending: HashMap<usize, usize> = HashMap::new();
        for (i, c) in a.iter().enumerate().take(ahi).skip(alo) {
            let mut next = HashMap::new();
            for &j in self.b2j.get(c).map_or(&[][..], Vec::as_slice) {
                if j < blo {
                    continue;
                }
                if j >= bhi {
                    break;
                }
                let k = j
                    .checked_sub(1)
                    .and_then(|p| ending.get(&p))
                    .map_or(0, |k| *k)
                    + 1;
                next.insert(j, k);
                if k > best {
                    (besti, bestj, best) = (i + 1 - k, j + 1 - k, k);
                }
            }
            ending = next;
        }
        while besti > alo && bestj > blo && a[besti - 1] == b[bestj - 1] {
            (besti, bestj, best) = (besti - 1, bestj - 1, best + 1);
        }
        while besti + best < ahi && bestj + best < bhi && a[besti + best] == b[bestj + best] {
            best += 1;
        }
        (besti, bestj, best)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closest_names_first_case_ignored_at_most_three() {
        assert_eq!(closest("gama", &["lam", "gamma", "weight"]), ["gamma"]);
        assert_eq!(closest("k", &["ts", "T", "K", "alpha"]), ["K"]);
        assert_eq!(
            closest("rms_eror", &["rms_error", "max_abs_error", "effort"]),
            ["rms_error", "max_abs_error"]
        );
        assert!(closest("zzz", &["rms_error", "effort"]).is_empty());
        let many: Vec<String> = (0..9).map(|i| format!("a{i}")).collect();
        let many: Vec<&str> = many.iter().map(String::as_str).collect();
        // Equal ratios: the larger name first, as Python's `heapq.nlargest` orders them.
        assert_eq!(closest("a", &many), ["a8", "a7", "a6"]);
        assert_eq!(
            closest("x", &["X", "x"]),
            ["X", "x"],
            "same but for case: both"
        );
        assert_eq!(closest("", &[""]), [""], "two empty names are alike");
    }

    #[test]
    fn the_suffix_quotes_the_names() {
        assert_eq!(
            did_you_mean("gama", &["gamma", "sigma"]),
            "; did you mean 'gamma' or 'sigma'?"
        );
        assert_eq!(did_you_mean("zzz", &["gamma"]), "");
        assert_eq!(
            did_you_mean_listed("k", "ts, T, K, alpha"),
            "; did you mean 'K'?"
        );
        assert_eq!(
            did_you_mean_listed("k", ""),
            "",
            "a plant without parameters"
        );
        let unknown = crate::Error::UnknownName {
            name: "uncertainty".into(),
            allowed: "keyed by parameters of ShipCourse (ts, T, K, alpha)".into(),
            got: "alfa".into(),
            names: vec!["ts".into(), "T".into(), "K".into(), "alpha".into()],
        };
        assert_eq!(
            unknown.to_string(),
            "uncertainty must be keyed by parameters of ShipCourse (ts, T, K, alpha), got \"alfa\"; \
             did you mean 'alpha'?"
        );
    }

    #[test]
    fn ratios_are_difflibs() {
        // difflib.SequenceMatcher(None, a, b).ratio() for these pairs.
        let ratio = |a: &str, b: &str| {
            let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
            Matcher::new(&b).ratio(&a)
        };
        assert_eq!(ratio("abcd", "bcde"), 0.75);
        assert_eq!(ratio("gamma", "gama"), 8.0 / 9.0);
        assert_eq!(ratio("sigma", "gama"), 2.0 * 3.0 / 9.0);
        assert_eq!(ratio("", "abc"), 0.0);
    }
}
