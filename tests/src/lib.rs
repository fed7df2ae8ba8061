//! Shared helpers of the integration tests: where the anchors are, and the tolerance table.
