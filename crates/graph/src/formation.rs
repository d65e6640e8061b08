//! The [`Formation`] type: desired agent positions p_i, from which the desired relative
//! displacements d_ij = p_i − p_j of eq. `formationerror_individual` are derived.

use std::f64::consts::TAU;

use crate::error::FormationError;
use crate::graph::Graph;

/// Desired positions p_i ∈ R^dim of `n_agents` agents, stored agent-major: position `i`
/// is `positions[i*dim..(i+1)*dim]` (the same layout as the stacked state X of
/// eq. `stacked_state`). Always has at least one agent and `dim >= 1`, with finite
/// coordinates.
///
/// Only relative displacements matter to the formation error, so formations that differ
/// by a [`translated`](Formation::translated) shift describe the same target shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Formation {
    dim: usize,
    positions: Vec<f64>,
}

/// `InvalidParameter` unless `value` is finite.
fn require_finite(name: &'static str, value: f64) -> Result<(), FormationError> {
    if !value.is_finite() {
        return Err(FormationError::InvalidParameter {
            name,
            reason: format!("must be finite, got {value}"),
        });
    }
    Ok(())
}

impl Formation {
    /// Regular N-gon: p_i = radius · (cos 2πi/N, sin 2πi/N), i = 0..N, so agent 0 sits at
    /// `(radius, 0)` and the centroid is the origin. `dim = 2`.
    ///
    /// # Errors
    /// [`FormationError::Empty`] if `n == 0`; [`FormationError::InvalidParameter`] if
    /// `radius` is not finite.
    pub fn regular_polygon(n: usize, radius: f64) -> Result<Formation, FormationError> {
        if n == 0 {
            return Err(FormationError::Empty);
        }
        require_finite("radius", radius)?;
        let positions = (0..n)
            .flat_map(|i| {
                let theta = TAU * i as f64 / n as f64;
                [radius * theta.cos(), radius * theta.sin()]
            })
            .collect();
        Ok(Formation { dim: 2, positions })
    }

    /// Agents on the first axis: p_i = (i·spacing, 0, …, 0) ∈ R^dim.
    ///
    /// # Errors
    /// [`FormationError::Empty`] if `n == 0`, [`FormationError::ZeroDim`] if `dim == 0`,
    /// [`FormationError::InvalidParameter`] if `spacing` is not finite.
    pub fn line(n: usize, spacing: f64, dim: usize) -> Result<Formation, FormationError> {
        if n == 0 {
            return Err(FormationError::Empty);
        }
        if dim == 0 {
            return Err(FormationError::ZeroDim);
        }
        require_finite("spacing", spacing)?;
        let mut positions = vec![0.0; n * dim];
        for i in 0..n {
            positions[i * dim] = i as f64 * spacing;
        }
        Ok(Formation { dim, positions })
    }

    /// Rectangular lattice: node `r*cols + c` at `(c·spacing, r·spacing)`, matching the
    /// numbering of [`Graph::grid`]. `dim = 2`.
    ///
    /// # Errors
    /// [`FormationError::Empty`] if `rows == 0` or `cols == 0`;
    /// [`FormationError::InvalidParameter`] if `spacing` is not finite.
    pub fn grid(rows: usize, cols: usize, spacing: f64) -> Result<Formation, FormationError> {
        if rows == 0 || cols == 0 {
            return Err(FormationError::Empty);
        }
        require_finite("spacing", spacing)?;
        let positions = (0..rows)
            .flat_map(|r| (0..cols).flat_map(move |c| [c as f64 * spacing, r as f64 * spacing]))
            .collect();
        Ok(Formation { dim: 2, positions })
    }

    /// Formation from explicit positions; the dimension is taken from agent 0.
    ///
    /// # Errors
    /// [`FormationError::Empty`] for no positions, [`FormationError::ZeroDim`] if agent 0
    /// has an empty position, [`FormationError::Ragged`] if some agent's length differs
    /// from agent 0's, [`FormationError::NonFinite`] for a NaN or infinite coordinate.
    pub fn from_positions(positions: Vec<Vec<f64>>) -> Result<Formation, FormationError> {
        let dim = positions.first().ok_or(FormationError::Empty)?.len();
        if dim == 0 {
            return Err(FormationError::ZeroDim);
        }
        let mut flat = Vec::with_capacity(positions.len() * dim);
        for (agent, p) in positions.iter().enumerate() {
            if p.len() != dim {
                return Err(FormationError::Ragged {
                    agent,
                    expected: dim,
                    got: p.len(),
                });
            }
            if let Some(&value) = p.iter().find(|x| !x.is_finite()) {
                return Err(FormationError::NonFinite { agent, value });
            }
            flat.extend_from_slice(p);
        }
        Ok(Formation {
            dim,
            positions: flat,
        })
    }

    /// Number of agents N.
    pub fn n_agents(&self) -> usize {
        self.positions.len() / self.dim
    }

    /// Spatial dimension n of each position.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Desired position p_i (length `dim`).
    ///
    /// # Panics
    /// If `i >= n_agents()`.
    pub fn position(&self, i: usize) -> &[f64] {
        assert!(
            i < self.n_agents(),
            "agent {i} out of range for {} agents",
            self.n_agents()
        );
        &self.positions[i * self.dim..(i + 1) * self.dim]
    }

    /// All positions, flat and agent-major (length `n_agents() * dim()`).
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }

    /// Writes the desired displacement d_ij = p_i − p_j (eq. `formationerror_individual`)
    /// into `out` without allocating.
    ///
    /// # Panics
    /// If `i` or `j` is out of range, or `out.len() != dim()`.
    pub fn displacement_into(&self, i: usize, j: usize, out: &mut [f64]) {
        assert_eq!(
            out.len(),
            self.dim,
            "displacement buffer has length {}, expected dim {}",
            out.len(),
            self.dim
        );
        let (pi, pj) = (self.position(i), self.position(j));
        for ((o, a), b) in out.iter_mut().zip(pi).zip(pj) {
            *o = a - b;
        }
    }

    /// Desired displacement d_ij = p_i − p_j as a new vector.
    ///
    /// # Panics
    /// If `i` or `j` is out of range.
    pub fn displacement(&self, i: usize, j: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.dim];
        self.displacement_into(i, j, &mut out);
        out
    }

    /// The same formation shifted by the constant vector `shift`; all displacements are
    /// unchanged.
    ///
    /// # Panics
    /// If `shift.len() != dim()`.
    pub fn translated(&self, shift: &[f64]) -> Formation {
        assert_eq!(
            shift.len(),
            self.dim,
            "shift has length {}, expected dim {}",
            shift.len(),
            self.dim
        );
        let positions = self
            .positions
            .chunks_exact(self.dim)
            .flat_map(|p| p.iter().zip(shift).map(|(x, s)| x + s))
            .collect();
        Formation {
            dim: self.dim,
            positions,
        }
    }

    /// Centroid (1/N) Σ_i p_i (length `dim`).
    pub fn centroid(&self) -> Vec<f64> {
        let mut c = vec![0.0; self.dim];
        for p in self.positions.chunks_exact(self.dim) {
            for (ck, x) in c.iter_mut().zip(p) {
                *ck += x;
            }
        }
        let n = self.n_agents() as f64;
        c.iter_mut().for_each(|ck| *ck /= n);
        c
    }

    /// Stacked desired displacements d of eq. `global_error_stack`: for each edge `(i, j)`
    /// of `graph.edges()` in order, the block d_ij = p_i − p_j, giving a vector of length
    /// `m · dim`. With this d, `(H ⊗ I_n) X − d = 0` exactly when X realises the formation
    /// up to translation (for a connected graph).
    ///
    /// # Panics
    /// If `graph.n_nodes() != n_agents()`.
    pub fn edge_displacements(&self, graph: &Graph) -> Vec<f64> {
        assert_eq!(
            graph.n_nodes(),
            self.n_agents(),
            "graph has {} nodes but formation has {} agents",
            graph.n_nodes(),
            self.n_agents()
        );
        let mut d = vec![0.0; graph.n_edges() * self.dim];
        for (block, &(i, j)) in d.chunks_exact_mut(self.dim).zip(graph.edges()) {
            self.displacement_into(i, j, block);
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: f64 = 1e-12;

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < TOL)
    }

    #[test]
    fn regular_polygon_geometry() {
        let r = 2.5;
        for n in [1, 3, 4, 7] {
            let f = Formation::regular_polygon(n, r).unwrap();
            assert_eq!((f.n_agents(), f.dim()), (n, 2));
            assert!(close(f.position(0), &[r, 0.0]));
            for i in 0..n {
                let p = f.position(i);
                assert!((p[0].hypot(p[1]) - r).abs() < TOL);
            }
            if n > 1 {
                assert!(close(&f.centroid(), &[0.0, 0.0]));
            }
        }
        // Counter-clockwise: agent 1 of a square is at (0, r).
        let sq = Formation::regular_polygon(4, 1.0).unwrap();
        assert!(close(sq.position(1), &[0.0, 1.0]));
    }

    #[test]
    fn line_and_grid_layout() {
        let l = Formation::line(4, 0.5, 3).unwrap();
        assert_eq!(l.positions().len(), 12);
        assert!(close(l.position(3), &[1.5, 0.0, 0.0]));
        let g = Formation::grid(2, 3, 2.0).unwrap();
        assert_eq!(g.n_agents(), 6);
        // Node r*cols + c = 1*3 + 2 = 5 at (c, r) * spacing.
        assert!(close(g.position(5), &[4.0, 2.0]));
        assert!(close(g.position(1), &[2.0, 0.0]));
    }

    #[test]
    fn from_positions_validation() {
        assert_eq!(
            Formation::from_positions(vec![]),
            Err(FormationError::Empty)
        );
        assert_eq!(
            Formation::from_positions(vec![vec![]]),
            Err(FormationError::ZeroDim)
        );
        assert_eq!(
            Formation::from_positions(vec![vec![0.0, 1.0], vec![2.0, 3.0], vec![1.0]]),
            Err(FormationError::Ragged {
                agent: 2,
                expected: 2,
                got: 1
            })
        );
        assert!(matches!(
            Formation::from_positions(vec![vec![0.0], vec![f64::NAN]]),
            Err(FormationError::NonFinite { agent: 1, .. })
        ));
        let f = Formation::from_positions(vec![vec![1.0, 2.0], vec![3.0, 4.0]]).unwrap();
        assert_eq!(f.positions(), &[1.0, 2.0, 3.0, 4.0]);
    }

    #[test]
    fn constructor_parameter_errors() {
        assert_eq!(
            Formation::regular_polygon(0, 1.0),
            Err(FormationError::Empty)
        );
        assert!(Formation::regular_polygon(3, f64::INFINITY).is_err());
        assert_eq!(Formation::line(3, 1.0, 0), Err(FormationError::ZeroDim));
        assert_eq!(Formation::line(0, 1.0, 2), Err(FormationError::Empty));
        assert!(Formation::line(3, f64::NAN, 2).is_err());
        assert_eq!(Formation::grid(0, 2, 1.0), Err(FormationError::Empty));
    }

    #[test]
    fn displacements_are_antisymmetric_and_additive() {
        let f = Formation::from_positions(vec![
            vec![0.0, 1.0, -2.0],
            vec![3.5, -1.0, 4.0],
            vec![-2.0, 7.0, 0.5],
        ])
        .unwrap();
        assert!(close(&f.displacement(0, 1), &[-3.5, 2.0, -6.0]));
        for i in 0..3 {
            assert!(close(&f.displacement(i, i), &[0.0; 3]));
            for j in 0..3 {
                let dij = f.displacement(i, j);
                let dji: Vec<f64> = f.displacement(j, i).iter().map(|x| -x).collect();
                assert!(close(&dij, &dji));
                for k in 0..3 {
                    let djk = f.displacement(j, k);
                    let sum: Vec<f64> = dij.iter().zip(&djk).map(|(a, b)| a + b).collect();
                    assert!(close(&sum, &f.displacement(i, k)));
                }
            }
        }
        let mut buf = [9.0; 3];
        f.displacement_into(2, 0, &mut buf);
        assert!(close(&buf, &[-2.0, 6.0, 2.5]));
    }

    #[test]
    fn translation_keeps_displacements() {
        let f = Formation::regular_polygon(5, 1.3).unwrap();
        let shift = [10.0, -4.0];
        let t = f.translated(&shift);
        assert_ne!(t, f);
        assert!(close(
            t.position(2),
            &[f.position(2)[0] + 10.0, f.position(2)[1] - 4.0]
        ));
        for i in 0..5 {
            for j in 0..5 {
                assert!(close(&t.displacement(i, j), &f.displacement(i, j)));
            }
        }
    }

    #[test]
    fn edge_displacements_follow_edge_order() {
        let g = Graph::path(3).unwrap();
        let f = Formation::line(3, 2.0, 2).unwrap();
        // Edges (0,1), (1,2): d = p_i - p_j = (-2, 0) each.
        assert_eq!(f.edge_displacements(&g), vec![-2.0, 0.0, -2.0, 0.0]);
    }

    #[test]
    #[should_panic(expected = "expected dim")]
    fn translated_panics_on_wrong_length() {
        let _ = Formation::line(2, 1.0, 2).unwrap().translated(&[1.0]);
    }
}
