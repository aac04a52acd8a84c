//! The rest cache of a block kernel: the part of a term that depends only on the rest shape,
//! evaluated once per rest shape instead of at every evaluation (partial evaluation).
//!
//! A term's kernels read the body `r`, the rest shape `s` and coefficients. The nodes of its
//! DAG that read `s` but not `r` (rest lengths `|d(s, j)|`, rest inner products
//! `<d(s, j), d(s, k)>`) have the same value at every evaluation of a site while the rest shape
//! stays. The *frontier* of those nodes, the ones a node reading `r` uses (or the kernel
//! itself, as an output), is what the flux kernel needs of the rest shape: `term_rest_block`
//! computes the frontier into cache rows, and `term_flux_block` reads it from there and never
//! computes anything below it. Since a cached value is the same DAG node emitted by the same
//! expression as in `term_flux`, the two kernels agree bit for bit.
//!
//! Nodes that read no jet at all (constants, coefficients and what is built of them) are not
//! cached: they are the same at every site, so a row of them would only cost memory traffic.

use crate::diff::Accum;
use crate::flux_parts::flux_parts;
use crate::ir::{Body, Dag, Id, Op, Shape, Space};

/// The nodes a term's block kernels pass through the cache, each list in id (topological)
/// order. Rows: the scalars, one each, then the vectors, `N` each.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RestCache {
    pub scalars: Vec<Id>,
    pub vectors: Vec<Id>,
}

impl RestCache {
    /// The counts as `TermInfo` carries them.
    pub fn counts(&self) -> (u8, u8) {
        (
            u8::try_from(self.scalars.len()).unwrap_or(u8::MAX),
            u8::try_from(self.vectors.len()).unwrap_or(u8::MAX),
        )
    }

    fn fits(&self) -> bool {
        self.scalars.len() <= u8::MAX as usize && self.vectors.len() <= u8::MAX as usize
    }
}

/// The rest cache of a term's block kernels, each given as the node of its value and the
/// plan of its fluxes (the density and the fluxes; the first variation and the linearised
/// fluxes): one cache that serves them all. `None` where the term cannot have block kernels:
/// it has inner sums, reads `q`, `t` or a field coefficient (`is_field` tells coefficients
/// apart by number), or its cache does not fit the counts of a `TermInfo`.
pub fn rest_cache(
    dag: &Dag,
    kernels: &[(Id, &[Accum])],
    is_field: impl Fn(u16) -> bool,
) -> Option<RestCache> {
    // The nodes whose values the kernels ask for, exactly as they spell the fluxes.
    let mut roots = Vec::new();
    for &(value, plan) in kernels {
        roots.push(value);
        for a in plan {
            let Accum::Slot { adj, .. } = a else {
                return None;
            };
            roots.extend(flux_parts(dag, *adj).into_iter().flat_map(|p| p.operands()));
        }
    }
    let reachable = dag.reachable(&roots);
    let len = reachable.last().map_or(0, |&id| id as usize + 1);
    // Whether a node reads the rest shape; children have smaller ids, so one ascending pass.
    let mut rest = vec![false; len];
    // Whether a node reads what changes between evaluations: the body, or a direction (which
    // `Node::dep` does not count, since it is constant for the derivatives in `r`).
    let mut live = vec![false; len];
    // Whether a node that is live uses it.
    let mut used_by_body = vec![false; len];
    for &id in &reachable {
        match dag.op(id) {
            Op::Sum(_) | Op::Point | Op::Time => return None,
            Op::Coef(i, _) if is_field(*i) => return None,
            Op::Jet(Body::S, _) => rest[id as usize] = true,
            Op::Jet(Body::D, _) => live[id as usize] = true,
            _ => {}
        }
        live[id as usize] |= dag.node(id).dep;
        for c in dag.children(id) {
            rest[id as usize] |= rest[c as usize];
            live[id as usize] |= live[c as usize];
        }
        let body = live[id as usize];
        for c in dag.children(id) {
            used_by_body[c as usize] |= body;
        }
    }
    let rest_only = |id: Id| rest[id as usize] && !live[id as usize];
    let frontier: Vec<Id> = reachable
        .iter()
        .copied()
        .filter(|&id| rest_only(id) && (used_by_body[id as usize] || roots.contains(&id)))
        .collect();
    let cacheable = |id: &Id| matches!(dag.shape(*id), Shape::Scalar | Shape::Vector(Space::N));
    let cache = if frontier.iter().all(cacheable) {
        let (scalars, vectors) = frontier
            .into_iter()
            .partition(|&id| dag.shape(id) == Shape::Scalar);
        RestCache { scalars, vectors }
    } else {
        slot_loads(dag, &reachable)
    };
    if cache.fits() {
        return Some(cache);
    }
    let loads = slot_loads(dag, &reachable);
    loads.fits().then_some(loads)
}

/// The fallback: the rest slots themselves, as vectors. Always correct, since every node that
/// reads the rest shape is computed from them.
fn slot_loads(dag: &Dag, reachable: &[Id]) -> RestCache {
    RestCache {
        scalars: Vec::new(),
        vectors: reachable
            .iter()
            .copied()
            .filter(|&id| matches!(dag.op(id), Op::Jet(Body::S, _)))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diff::Accum;
    use crate::ir::{Ax, SlotKey};
    use crate::typed::CoefKind;

    /// The rest cache of every term of `src`, after differentiation and simplification as
    /// code generation sees them, with the DAG for inspection.
    fn caches(src: &str) -> Vec<(Dag, Option<RestCache>)> {
        let ast = crate::parse::parse(src.parse().unwrap()).unwrap();
        let ps = crate::check::check(&ast).unwrap_or_else(|e| panic!("{src}: {e}"));
        let p = &ps[0];
        p.terms
            .iter()
            .map(|term| {
                let mut dag = Dag::new();
                let root = crate::lower::term(&mut dag, term);
                let plan = crate::diff::flux(&mut dag, root);
                let (density, plan) = crate::simplify::kernel(&mut dag, root, &plan);
                let cache = rest_cache(&dag, &[(density, &plan)], |i| {
                    p.coeffs[i as usize].kind == CoefKind::Field
                });
                (dag, cache)
            })
            .collect()
    }

    fn one(src: &str) -> (Dag, RestCache) {
        let (dag, cache) = caches(src).remove(0);
        (dag, cache.expect("a block kernel"))
    }

    fn rest_slot(dag: &Dag, id: Id) -> SlotKey {
        match dag.op(id) {
            Op::Jet(Body::S, slot) => *slot,
            op => panic!("not a rest slot: {op:?}"),
        }
    }

    const J: Ax = Ax::Var(0);
    const K: Ax = Ax::Var(1);

    #[test]
    fn bending_caches_the_rest_curvature() {
        let (dag, cache) = one(
            "struct B { c: per_axis } density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2;",
        );
        assert!(cache.vectors.is_empty(), "{cache:?}");
        let [n] = cache.scalars[..] else {
            panic!("{cache:?}")
        };
        let Op::Norm(v) = *dag.op(n) else {
            panic!("{:?}", dag.op(n))
        };
        assert_eq!(rest_slot(&dag, v), SlotKey::D2(J, J));
    }

    #[test]
    fn stretch_caches_the_rest_length() {
        let (dag, cache) =
            one("struct S { c: per_axis } density = sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2;");
        let [n] = cache.scalars[..] else {
            panic!("{cache:?}")
        };
        assert!(matches!(*dag.op(n), Op::Norm(v) if rest_slot(&dag, v) == SlotKey::D1(J)));
        assert!(cache.vectors.is_empty());
    }

    #[test]
    fn shear_caches_the_rest_inner_product() {
        let (dag, cache) = one(
            "struct S { c: per_pair } density = sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;",
        );
        let [d] = cache.scalars[..] else {
            panic!("{cache:?}")
        };
        let Op::Dot(a, b) = *dag.op(d) else {
            panic!("{:?}", dag.op(d))
        };
        let mut slots = [rest_slot(&dag, a), rest_slot(&dag, b)];
        slots.sort_by_key(|s| format!("{s:?}"));
        assert_eq!(slots, [SlotKey::D1(J), SlotKey::D1(K)]);
        assert!(cache.vectors.is_empty());
    }

    /// A rest slot read linearly is itself the frontier: the flux of `d(r, j)` is `d(s, j)`.
    #[test]
    fn a_linear_rest_slot_is_a_cached_vector() {
        let (dag, cache) = one("struct L {} density = sum(j) <d(r, j), d(s, j)>;");
        assert!(cache.scalars.is_empty());
        let [v] = cache.vectors[..] else {
            panic!("{cache:?}")
        };
        assert_eq!(rest_slot(&dag, v), SlotKey::D1(J));
    }

    /// The largest rest-only subexpression is cached, with its coefficients; the pieces
    /// inside it are not.
    #[test]
    fn largest_rest_only_subexpressions() {
        let (dag, cache) =
            one("struct P { a: scalar } density = |d(r, 0)| * sqrt(a + |d(s, 0)|^2);");
        let [x] = cache.scalars[..] else {
            panic!("{cache:?}")
        };
        assert!(matches!(dag.op(x), Op::F1(crate::ir::Fn1::Sqrt, _)));
        // Both the shared rest length and the rest vector, since both meet the body.
        let (dag, cache) = one("struct P {} density = |d(s, 0)| * <r, d(s, 0)>;");
        assert_eq!(cache.scalars.len(), 1, "{cache:?}");
        assert!(matches!(dag.op(cache.scalars[0]), Op::Norm(_)));
        assert_eq!(cache.vectors.len(), 1, "{cache:?}");
        assert_eq!(rest_slot(&dag, cache.vectors[0]), SlotKey::D1(Ax::Fixed(0)));
    }

    /// Constants and coefficients are never cached, nor what is built of them alone.
    #[test]
    fn coefficients_alone_are_not_cached() {
        let (_, cache) =
            one("struct P { a: scalar, b: per_axis } density = sum(j) sqrt(a) * b[j] * |d(r, j)|;");
        assert_eq!(
            cache,
            RestCache {
                scalars: vec![],
                vectors: vec![]
            }
        );
    }

    /// A rest-only output of the kernel is cached too: the density of a term that reads no
    /// body slot, a flux that is a rest slot.
    #[test]
    fn rest_only_outputs() {
        let all = caches("struct P {} density = |r| + |d(s, 0)|^3 + <r, s>;");
        let (dag, cache) = &all[1];
        let cache = cache.as_ref().expect("a block kernel");
        assert_eq!(cache.vectors, vec![]);
        let [x] = cache.scalars[..] else {
            panic!("{cache:?}")
        };
        assert!(!dag.node(x).dep);
        let (dag, cache) = &all[2];
        let cache = cache.as_ref().expect("a block kernel");
        assert_eq!(cache.scalars, vec![]);
        let [v] = cache.vectors[..] else {
            panic!("{cache:?}")
        };
        assert_eq!(rest_slot(dag, v), SlotKey::Value);
    }

    /// Terms that cannot have block kernels have no cache.
    #[test]
    fn no_cache_without_block_kernels() {
        let all = caches(
            "struct P { w: field } density = |sum(j) d(r, j, j)|^2 + |r| * q[0] + t * |r| + w * |r - s|^2 + |r - s|;",
        );
        let got: Vec<bool> = all.iter().map(|(_, c)| c.is_some()).collect();
        assert_eq!(got, [false, false, false, false, true]);
    }

    /// A frontier node that is not a scalar or a vector of R^N: the rest slots are cached.
    #[test]
    fn other_shapes_fall_back_to_the_slots() {
        let mut dag = Dag::new();
        let s = dag.jet(Body::S, SlotKey::D1(J));
        let r = dag.jet(Body::R, SlotKey::D1(J));
        let (ns, nr) = (dag.norm(s), dag.norm(r));
        let m = Shape::Vector(Space::M);
        let (bs, br) = (
            dag.basis(Ax::Fixed(0), ns, m),
            dag.basis(Ax::Fixed(0), nr, m),
        );
        let density = dag.dot(bs, br);
        let plan = [Accum::Slot {
            slot: SlotKey::D1(J),
            adj: r,
        }];
        let cache = rest_cache(&dag, &[(density, &plan)], |_| false).expect("a block kernel");
        assert_eq!(
            cache,
            RestCache {
                scalars: vec![],
                vectors: vec![s]
            }
        );
    }
}
