//! Integration tests of the fjstack workspace live in `tests/`.
