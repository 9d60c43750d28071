//! The operator's services of the serocs node: `~stop`, `~resume` and `~reset_fault`
//! (std_srvs/Trigger), each handing its command to the control loop through the
//! [`OperatorDesk`](crate::operator::OperatorDesk) and answering with the session's reply
//! (`success`, `message`), or `success: false, "control loop did not answer"` after
//! [`ANSWER_TIMEOUT`](crate::operator::ANSWER_TIMEOUT).
//!
//! ```text
//! rosservice call /serocs/stop          # the robot holds, fault operator_stop
//! rosservice call /serocs/resume        # motion restarts from the measured position
//! rosservice call /serocs/reset_fault   # clears a latched fault once its cause is gone
//! ```

use super::node::{Node, NodeError};
use crate::operator::{ANSWER_TIMEOUT, OperatorDesk};
use serocs_control::session::OperatorCommand;
use serocs_ros1_msgs::std_srvs::{Trigger, TriggerResponse};

/// The commands served, by their private service names.
pub const SERVICES: [(&str, OperatorCommand); 3] = [
    ("~stop", OperatorCommand::Stop),
    ("~resume", OperatorCommand::Resume),
    ("~reset_fault", OperatorCommand::ResetFault),
];

/// Advertises [`SERVICES`] on `node`, answered through `desk`.
pub fn advertise(node: &Node, desk: &OperatorDesk) -> Result<(), NodeError> {
    for (name, command) in SERVICES {
        let desk = desk.clone();
        node.advertise_service::<Trigger>(name, move |_request| {
            let answer = desk.call(command, ANSWER_TIMEOUT);
            crate::operator::log_answer("ROS service", command, &answer);
            Ok(TriggerResponse {
                success: answer.accepted,
                message: answer.message,
            })
        })?;
    }
    Ok(())
}
