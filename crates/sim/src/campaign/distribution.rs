//! The distributions a campaign draws a scenario key's value from, written as in the campaign
//! file: `uniform(a, b)`, `normal(mean, std)`, `normal(mean, std, min, max)` (truncated to
//! `[min, max]` by rejection), `integer(a, b)` (both ends included) and `choice([v1, v2, …])`
//! (any TOML values, equally likely).
//!
//! A drawn value is TOML text, ready for a `--set KEY=VALUE` override and for a CSV cell.

use rand::Rng;
use rand_distr::{Distribution as _, Normal, Uniform};

/// One input's distribution.
#[derive(Debug, Clone, PartialEq)]
pub enum Distribution {
    /// Uniform on `[low, high)`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Normal, optionally truncated to `bounds`.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (> 0).
        std: f64,
        /// `[min, max]` the draws are kept within, if given.
        bounds: Option<(f64, f64)>,
    },
    /// A whole number in `[low, high]`.
    Integer {
        /// Smallest value.
        low: i64,
        /// Largest value.
        high: i64,
    },
    /// One of the values (TOML text each), equally likely.
    Choice(Vec<String>),
}

/// Most draws a truncated normal may reject before it gives up (the bounds are checked to hold
/// a fair share of the mass, so this is never reached in practice).
const MAX_REJECTIONS: usize = 100_000;

impl Distribution {
    /// Parses `text` (e.g. `uniform(0, 360)`); the error says what is wrong.
    pub fn parse(text: &str) -> Result<Self, String> {
        let text = text.trim();
        let (name, inside) = text
            .split_once('(')
            .and_then(|(name, rest)| rest.strip_suffix(')').map(|inside| (name.trim(), inside)))
            .ok_or_else(|| {
                format!(
                    "{text:?} is not a distribution: expected uniform(a, b), normal(mean, std), \
                     normal(mean, std, min, max), integer(a, b) or choice([v1, v2, ...])"
                )
            })?;
        match name {
            "uniform" => {
                let [low, high] = numbers::<2>(name, inside)?;
                if low >= high {
                    return Err(format!("uniform({low}, {high}): a must be less than b"));
                }
                if Uniform::new(low, high).is_err() {
                    return Err(format!(
                        "uniform({low}, {high}): the range is too wide to draw from"
                    ));
                }
                Ok(Self::Uniform { low, high })
            }
            "normal" => {
                let values = parse_numbers(name, inside)?;
                let (mean, std, bounds) = match values[..] {
                    [mean, std] => (mean, std, None),
                    [mean, std, min, max] => (mean, std, Some((min, max))),
                    _ => {
                        return Err(format!(
                            "normal takes (mean, std) or (mean, std, min, max), not {} values",
                            values.len()
                        ));
                    }
                };
                if std <= 0.0 {
                    return Err(format!("normal: std must be positive, not {std}"));
                }
                if let Some((min, max)) = bounds {
                    if min >= max {
                        return Err(format!("normal: min {min} must be less than max {max}"));
                    }
                    // At least 0.1 % of the mass inside, so rejection sampling stays quick.
                    let mass = normal_cdf((max - mean) / std) - normal_cdf((min - mean) / std);
                    if mass < 1e-3 {
                        return Err(format!(
                            "normal({mean}, {std}, {min}, {max}): the bounds hold {:.2e} of the \
                             distribution; at least 0.001 is needed",
                            mass.max(0.0)
                        ));
                    }
                }
                Ok(Self::Normal { mean, std, bounds })
            }
            "integer" => {
                let [low, high] = numbers::<2>(name, inside)?;
                let whole = |v: f64| v.fract() == 0.0 && v.abs() < 2f64.powi(53);
                if !whole(low) || !whole(high) {
                    return Err(format!(
                        "integer({low}, {high}): the bounds must be whole numbers"
                    ));
                }
                if low > high {
                    return Err(format!("integer({low}, {high}): a must not exceed b"));
                }
                Ok(Self::Integer {
                    low: low as i64,
                    high: high as i64,
                })
            }
            "choice" => {
                let document = format!("v = {inside}");
                let table: toml::Table = toml::from_str(&document).map_err(|e| {
                    format!(
                        "choice({inside}): not a TOML array of values ({})",
                        e.message().trim()
                    )
                })?;
                let Some(toml::Value::Array(values)) = table.get("v") else {
                    return Err(format!(
                        "choice({inside}): expected an array, as in choice([3, 4])"
                    ));
                };
                if values.is_empty() {
                    return Err("choice([]): give at least one value".to_string());
                }
                Ok(Self::Choice(values.iter().map(value_text).collect()))
            }
            other => Err(format!(
                "unknown distribution {other:?}: expected uniform, normal, integer or choice"
            )),
        }
    }

    /// Whether the values are categories (a `choice`): the statistics are split by them.
    pub fn is_choice(&self) -> bool {
        matches!(self, Self::Choice(_))
    }

    /// One draw, as TOML text.
    pub fn draw(&self, rng: &mut impl Rng) -> String {
        match self {
            Self::Uniform { low, high } => match Uniform::new(*low, *high) {
                Ok(u) => float_text(u.sample(rng)),
                Err(_) => float_text(*low),
            },
            Self::Normal { mean, std, bounds } => {
                let Ok(normal) = Normal::new(*mean, *std) else {
                    return float_text(*mean);
                };
                let Some((min, max)) = bounds else {
                    return float_text(normal.sample(rng));
                };
                for _ in 0..MAX_REJECTIONS {
                    let v = normal.sample(rng);
                    if (*min..=*max).contains(&v) {
                        return float_text(v);
                    }
                }
                float_text(mean.clamp(*min, *max))
            }
            Self::Integer { low, high } => match Uniform::new_inclusive(*low, *high) {
                Ok(u) => u.sample(rng).to_string(),
                Err(_) => low.to_string(),
            },
            Self::Choice(values) => {
                let index = match Uniform::new(0, values.len()) {
                    Ok(u) => u.sample(rng),
                    Err(_) => 0,
                };
                values[index].clone()
            }
        }
    }
}

/// Φ(x), the standard normal distribution function, from the complementary error function
/// (Numerical Recipes' Chebyshev fit `erfcc`, fractional error below 1.2·10⁻⁷).
fn normal_cdf(x: f64) -> f64 {
    let z = (x / std::f64::consts::SQRT_2).abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let erfc = t * poly.exp();
    if x >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

/// A float as TOML text that reads back to the same value (`{:?}` keeps a `.0` on whole
/// numbers, so a float key never receives an integer).
fn float_text(v: f64) -> String {
    format!("{v:?}")
}

/// A TOML value as inline TOML text.
fn value_text(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => toml::Value::String(s.clone()).to_string(),
        other => other.to_string(),
    }
}

fn parse_numbers(name: &str, inside: &str) -> Result<Vec<f64>, String> {
    inside
        .split(',')
        .map(|part| {
            let part = part.trim();
            part.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{name}({inside}): {part:?} is not a finite number"))
        })
        .collect()
}

fn numbers<const N: usize>(name: &str, inside: &str) -> Result<[f64; N], String> {
    let values = parse_numbers(name, inside)?;
    values
        .try_into()
        .map_err(|v: Vec<f64>| format!("{name} takes {N} values, not {}", v.len()))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests fail loudly on purpose")]

    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;

    #[test]
    fn each_form_parses_and_draws_within_its_support() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let uniform = Distribution::parse(" uniform(0, 360) ").unwrap();
        let normal = Distribution::parse("normal(1.5, 0.5, 1, 2)").unwrap();
        let integer = Distribution::parse("integer(3, 5)").unwrap();
        let choice = Distribution::parse(r#"choice(["log", "power"])"#).unwrap();
        let mut seen_integers = std::collections::BTreeSet::new();
        let mut sum = 0.0;
        for _ in 0..2000 {
            let u: f64 = uniform.draw(&mut rng).parse().unwrap();
            assert!((0.0..360.0).contains(&u));
            sum += u;
            let n: f64 = normal.draw(&mut rng).parse().unwrap();
            assert!((1.0..=2.0).contains(&n));
            seen_integers.insert(integer.draw(&mut rng).parse::<i64>().unwrap());
            let c = choice.draw(&mut rng);
            assert!(c == "\"log\"" || c == "\"power\"", "{c}");
        }
        assert_eq!(seen_integers.into_iter().collect::<Vec<_>>(), [3, 4, 5]);
        // The mean of 2000 uniform draws on [0, 360) is 180 ± 2.3 (1σ).
        assert!((sum / 2000.0 - 180.0).abs() < 10.0);
        assert!(choice.is_choice() && !uniform.is_choice());
        // Φ against known values (to the fit's accuracy).
        for (x, phi) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746),
            (-1.96, 0.024_997_895),
            (3.0, 0.998_650_102),
        ] {
            assert!(
                (normal_cdf(x) - phi).abs() < 1e-7,
                "Φ({x}) = {}",
                normal_cdf(x)
            );
        }
        // Whole floats stay floats in TOML.
        assert_eq!(float_text(2.0), "2.0");
    }

    #[test]
    fn malformed_distributions_say_what_is_wrong() {
        for (text, expected) in [
            ("gamma(1, 2)", "unknown distribution \"gamma\""),
            ("uniform(5, 1)", "a must be less than b"),
            ("uniform(1)", "uniform takes 2 values, not 1"),
            ("uniform(a, 1)", "\"a\" is not a finite number"),
            ("normal(0, -1)", "std must be positive"),
            ("normal(0, 1, 10, 20)", "at least 0.001"),
            ("normal(0, 1, 2.999, 3.0)", "at least 0.001"),
            ("uniform(-1e308, 1e308)", "too wide"),
            ("normal(0, 1, 2)", "(mean, std) or (mean, std, min, max)"),
            ("integer(1.5, 3)", "must be whole numbers"),
            ("choice([])", "at least one value"),
            ("choice(3)", "expected an array"),
            ("uniform 0, 1", "is not a distribution"),
        ] {
            let error = Distribution::parse(text).unwrap_err();
            assert!(error.contains(expected), "{text}: {error}");
        }
    }
}
