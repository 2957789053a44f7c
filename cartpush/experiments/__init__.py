"""The paper's experiments as runnable functions (used by ``cartpush bench``)."""
