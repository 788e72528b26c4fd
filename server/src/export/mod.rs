//! Exports in other ecosystems' standard forms (issue 17): the clinical record as a FHIR R4
//! `Bundle` ([`fhir`]) for a clinic's records, and the robot plan's execution graph as a
//! BehaviorTree.CPP v4 tree ([`btcpp`]) for robots built on ROS 2. Pure builders over values
//! the service layer has read (and audited); no SQL or HTTP here beyond media types.
pub mod btcpp;
pub mod fhir;
