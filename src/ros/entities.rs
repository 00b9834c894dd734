//! The DDS entities the node creates: its topics' names, publishers and parameter servers,
//! all reliable, volatile, keep last [`QOS_DEPTH`] (the ROS default for publishers).

use std::sync::Arc;

use ros2_client::qos::{History, QosProfile};
use ros2_client::{
    Message, MessageTypeName, Name, Node, Publisher, Server, ServiceMapping, ServiceTypeName,
};
use serde::{Serialize, Serializer};

use super::error::NodeError;
use super::msgs::Float64;

/// History depth of the node's topics (the ROS default profile's).
pub const QOS_DEPTH: usize = 10;

/// Reliable, volatile, keep last 10: the ROS default for publishers.
pub fn reliable_qos() -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth: QOS_DEPTH })
}

pub fn ros_name(full: &str) -> Result<Name, NodeError> {
    Name::parse(full).map_err(|e| NodeError::Name(format!("topic name '{full}': {e}")))
}

/// A message the supervisor keeps and reuses, published without copying it: serialized
/// exactly as `T` (DDS serializes at once and drops the sample, so the supervisor's `Arc`
/// is unique again afterwards).
pub struct Shared<T>(pub Arc<T>);

impl<T: Serialize> Serialize for Shared<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.0.as_ref().serialize(serializer)
    }
}

pub fn publisher<M: Serialize>(
    node: &mut Node,
    full_name: &str,
    package: &str,
    type_name: &str,
) -> Result<Publisher<M>, NodeError> {
    let topic = node
        .create_topic(
            &ros_name(full_name)?,
            MessageTypeName::new(package, type_name),
            &reliable_qos(),
        )
        .map_err(|e| NodeError::dds(format!("topic {full_name}"), e))?;
    node.create_publisher(&topic, Some(reliable_qos()))
        .map_err(|e| NodeError::dds(format!("publisher {full_name}"), e))
}

/// A server in ros2-client's Enhanced mapping; with [`super::services`]'s request and reply
/// types it answers rmw_cyclonedds_cpp's clients too.
pub fn server<Req, Resp>(
    node: &mut Node,
    fqn: &str,
    service: &str,
    type_name: &str,
) -> Result<Server<Req, Resp>, NodeError>
where
    Req: Message + Clone + 'static,
    Resp: Message + 'static,
{
    let name = Name::new(fqn, service)
        .map_err(|e| NodeError::Name(format!("service name {fqn}/{service}: {e}")))?;
    node.create_server(
        ServiceMapping::Enhanced,
        &name,
        &ServiceTypeName::new("rcl_interfaces", type_name),
        reliable_qos(),
        reliable_qos(),
    )
    .map_err(|e| NodeError::dds(format!("service {fqn}/{service}"), e))
}

/// One `std_msgs/Float64` publisher per thruster topic.
pub fn thruster_publishers(
    node: &mut Node,
    topics: &[String],
) -> Result<Vec<Publisher<Float64>>, NodeError> {
    topics
        .iter()
        .map(|t| publisher(node, t, "std_msgs", "Float64"))
        .collect()
}
