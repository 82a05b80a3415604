//! Disjoint sets with the smallest member as root.

/// Disjoint sets over `0..n` with path halving; the root of a set is its smallest member,
/// which keeps the structure deterministic and makes every parent index at most its child's.
pub(super) struct UnionFind {
    pub(super) parent: Vec<u32>,
}

impl UnionFind {
    pub(super) fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
        }
    }

    /// `n` singletons in the allocation of `parent`.
    pub(super) fn reusing(mut parent: Vec<u32>, n: usize) -> Self {
        parent.clear();
        parent.extend(0..n as u32);
        UnionFind { parent }
    }

    #[inline]
    pub(super) fn find(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let grand = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = grand;
            i = grand;
        }
        i
    }

    /// Joins the sets of the roots `ra` and `rb` under the smaller one, which it returns.
    #[inline]
    pub(super) fn link(&mut self, ra: u32, rb: u32) -> u32 {
        if ra == rb {
            return ra;
        }
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        self.parent[hi as usize] = lo;
        lo
    }

    #[inline]
    pub(super) fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        self.link(ra, rb);
    }

    /// Points every member straight at its root, in one forward pass: a parent never has a
    /// larger index than its child (roots are the smallest members and path halving only
    /// moves pointers down), so each parent is final when its children are visited.
    pub(super) fn flatten(&mut self) {
        for j in 0..self.parent.len() {
            let r = self.parent[self.parent[j] as usize];
            self.parent[j] = r;
        }
    }
}
