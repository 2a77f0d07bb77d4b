//! Jacobians recorded from a model run (`../data/amt4_us06_jacobians.txt`, whose header
//! says how), for the linear-algebra timings and tests.

use blocksim_solvers::{Jacobian, Sparsity};

/// The Jacobians of one model and the sparsity the model declares.
pub struct Recording {
    pub pattern: Sparsity,
    /// (evaluation time, Jacobian stored densely, as the solvers store a Jacobian whose
    /// pattern favours dense LU).
    pub jacobians: Vec<(f64, Jacobian)>,
}

/// amt4_us06's four most frequent Jacobian structures (35 states).
pub fn amt4_us06() -> Recording {
    parse(include_str!("../data/amt4_us06_jacobians.txt"))
}

fn parse(text: &str) -> Recording {
    let mut columns: Vec<Vec<usize>> = Vec::new();
    let mut jacobians: Vec<(f64, Jacobian)> = Vec::new();
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')) {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let number = |s: &str| s.trim_end_matches(':').parse::<f64>().unwrap_or_else(|e| panic!("{line:?}: {e}"));
        match fields[0] {
            "pattern" => columns = vec![Vec::new(); number(fields[1]) as usize],
            "jacobian" => jacobians.push((number(fields[2]), Jacobian::zeros(number(fields[1]) as usize))),
            column if column.ends_with(':') => {
                columns[number(column) as usize] = fields[1..].iter().map(|&r| number(r) as usize).collect();
            }
            _ => {
                let (_, jac) = jacobians.last_mut().expect("an entry before the first `jacobian` line");
                jac.set(number(fields[0]) as usize, number(fields[1]) as usize, number(fields[2]));
            }
        }
    }
    Recording { pattern: Sparsity::from_columns(columns.len(), &columns), jacobians }
}
