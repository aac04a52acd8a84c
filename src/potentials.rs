//! The paper's three internal potentials, declared with [`crate::potential!`].
