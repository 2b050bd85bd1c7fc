//! Gait patterns, contact schedules and support polygon sequences (ALGORITHMS.md section 2).
