//! The on-robot RobOTA agent.
