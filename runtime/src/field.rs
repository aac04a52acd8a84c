//! Coefficient fields: coefficients given as functions of the point `q`.

use std::fmt;
use std::sync::Arc;

/// A scalar coefficient field `c(q)`, evaluated wherever a term is evaluated.
#[derive(Clone)]
pub struct Field<T, const M: usize>(Arc<dyn Fn(&[T; M]) -> T + Send + Sync>);

impl<T, const M: usize> Field<T, M> {
    /// Wraps a function of `q`.
    pub fn new(f: impl Fn(&[T; M]) -> T + Send + Sync + 'static) -> Self {
        Self(Arc::new(f))
    }

    /// The field's value at `q`.
    #[inline]
    pub fn at(&self, q: &[T; M]) -> T {
        (self.0)(q)
    }
}

impl<T: Copy + Send + Sync + 'static, const M: usize> Field<T, M> {
    /// The field that is `value` everywhere.
    pub fn constant(value: T) -> Self {
        Self::new(move |_| value)
    }
}

impl<T, const M: usize> fmt::Debug for Field<T, M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Field(<fn>)")
    }
}
