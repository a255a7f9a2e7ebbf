//! Simplification: polynomials to a small shared DAG.
