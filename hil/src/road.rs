//! Road profiles (placeholder until the road module lands).
