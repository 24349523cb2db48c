//! [`RosNode`]: a ros2-client node set up the ROS way (domain, names, parameters, sim time) and
//! typed publishers and subscriptions from [`msgs::topics::Topic`] constants.

use futures::StreamExt;
use ros2_client::dds::{Context, ContextOptions, Node, Publisher, Server, ServiceMapping, Subscription};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile, ServiceTypeName};

use msgs::builtin_interfaces::Time;
use msgs::qos::{self, Qos};
use msgs::registry;
use msgs::std_srvs::{Trigger_Request, Trigger_Response};
use msgs::topics::{self, Topic};
use msgs::RosMessage;

use crate::args::RosArgs;
use crate::clock::Clock;
use crate::names::{NameError, Names};
use crate::params::{ConfigError, NodeConfig, Params};
use crate::RuntimeError;

/// The largest domain id the RTPS port mapping allows.
pub const MAX_DOMAIN_ID: u16 = 232;

/// `ROS_DOMAIN_ID` as ROS reads it: unset or empty means 0.
pub fn domain_id_from(value: Option<&str>) -> Result<u16, RuntimeError> {
    match value.map(str::trim) {
        None | Some("") => Ok(0),
        Some(v) => match v.parse::<u16>() {
            Ok(id) if id <= MAX_DOMAIN_ID => Ok(id),
            _ => Err(RuntimeError::DomainId(v.to_string())),
        },
    }
}

/// Converts a profile of ours to ros2-client's.
pub fn qos_profile(q: &Qos) -> QosProfile {
    let p = QosProfile::publisher_default().history(History::KeepLast { depth: q.depth as usize });
    let p = match q.reliability {
        qos::Reliability::BestEffort => p.reliability(Reliability::BestEffort),
        qos::Reliability::Reliable => p.reliability(Reliability::Reliable { when_full: WhenFull::DEFAULT }),
    };
    match q.durability {
        qos::Durability::Volatile => p.durability(Durability::Volatile),
        qos::Durability::TransientLocal => p.durability(Durability::TransientLocal),
    }
}

/// A topic found by discovery.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct DiscoveredTopic {
    /// ROS name (`/robopack/particles`).
    pub name: String,
    /// ROS type name (`sensor_msgs/msg/PointCloud2`), or the DDS name when it is not a ROS type.
    pub type_name: String,
}

/// A running ROS 2 node.
pub struct RosNode {
    context: Context,
    node: Node,
    names: Names,
    params: Params,
    clock: Clock,
}

impl RosNode {
    /// Creates the node. Must run inside a tokio runtime (the spinner and `/clock` reader are
    /// tasks on it). `use_sim_time` is read from the parameters and not passed to the config.
    pub fn new(default_name: &str, args: &RosArgs) -> Result<RosNode, RuntimeError> {
        let domain = domain_id_from(std::env::var("ROS_DOMAIN_ID").ok().as_deref())?;
        Self::with_domain(default_name, args, domain)
    }

    /// As [`RosNode::new`] with an explicit domain id (tests isolate themselves this way).
    pub fn with_domain(default_name: &str, args: &RosArgs, domain: u16) -> Result<RosNode, RuntimeError> {
        let rt = tokio::runtime::Handle::try_current().map_err(|_| RuntimeError::NoRuntime)?;
        let names = Names::new(default_name, args)?;
        let mut params = Params::collect(&names, args)?;
        let use_sim_time = params.take_bool("use_sim_time")?.unwrap_or(false);
        let context = Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(|e| RuntimeError::Dds(format!("creating the DDS participant on domain {domain}: {e:?}")))?;
        let node_name = NodeName::new(names.namespace(), names.node_name())
            .map_err(|e| RuntimeError::Dds(format!("node name {}: {e:?}", names.fully_qualified_node_name())))?;
        let mut node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(true))
            .map_err(|e| RuntimeError::Dds(format!("creating node {}: {e:?}", names.fully_qualified_node_name())))?;
        let spinner = node.spinner().map_err(|e| RuntimeError::Dds(format!("node spinner: {e:?}")))?;
        rt.spawn(async move {
            if let Err(e) = spinner.spin().await {
                tracing::error!("ROS node spinner stopped: {e:?}");
            }
        });
        let clock = if use_sim_time { Clock::simulated() } else { Clock::system() };
        let mut me = RosNode { context, node, names, params, clock };
        if use_sim_time {
            me.follow_clock(&rt)?;
        }
        Ok(me)
    }

    /// Subscribes to `/clock` (rosgraph_msgs/Clock) and drives the simulated clock with it.
    fn follow_clock(&mut self, rt: &tokio::runtime::Handle) -> Result<(), RuntimeError> {
        let sub = self.subscription(&topics::CLOCK)?;
        let clock = self.clock.clone();
        rt.spawn(async move {
            let mut stream = Box::pin(sub.async_stream());
            while let Some(r) = stream.next().await {
                match r {
                    Ok((c, _)) => clock.set_sim_time(c.clock),
                    Err(e) => tracing::warn!(topic = "/clock", "bad /clock message: {e:?}"),
                }
            }
        });
        Ok(())
    }

    pub fn names(&self) -> &Names {
        &self.names
    }

    /// `/ns/name`.
    pub fn fully_qualified_name(&self) -> String {
        self.names.fully_qualified_node_name()
    }

    /// Logger name as rclcpp forms it: `ns.name` without the leading slash.
    pub fn logger_name(&self) -> String {
        self.fully_qualified_name().trim_start_matches('/').replace('/', ".")
    }

    pub fn clock(&self) -> Clock {
        self.clock.clone()
    }

    /// Now on the node's clock (simulated when `use_sim_time` is set).
    pub fn now(&self) -> Time {
        self.clock.now()
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The node's config from its parameters files and `-p` overrides, validated.
    pub fn config<C: NodeConfig>(&self) -> Result<C, ConfigError> {
        self.params.to_config()
    }

    /// The name `topic` is used under after namespace and remapping.
    pub fn resolve<M: RosMessage>(&self, topic: &Topic<M>) -> Result<String, NameError> {
        self.names.resolve(&topic.name)
    }

    fn dds_topic<M: RosMessage>(&mut self, topic: &Topic<M>, q: &QosProfile) -> Result<ros2_client::dds::rustdds::Topic, RuntimeError> {
        let resolved = self.resolve(topic)?;
        let name = Name::parse(&resolved).map_err(|e| RuntimeError::Dds(format!("topic {resolved}: {e:?}")))?;
        self.node
            .create_topic(&name, MessageTypeName::new(M::PACKAGE, M::NAME), q)
            .map_err(|e| RuntimeError::Dds(format!("topic {resolved}: {e:?}")))
    }

    /// A publisher on `topic` with the topic's QoS.
    pub fn publisher<M: RosMessage>(&mut self, topic: &Topic<M>) -> Result<Publisher<M>, RuntimeError> {
        self.publisher_with_qos(topic, &topic.qos)
    }

    pub fn publisher_with_qos<M: RosMessage>(&mut self, topic: &Topic<M>, q: &Qos) -> Result<Publisher<M>, RuntimeError> {
        let profile = qos_profile(q);
        let t = self.dds_topic(topic, &profile)?;
        self.node
            .create_publisher(&t, Some(profile))
            .map_err(|e| RuntimeError::Dds(format!("publisher on {}: {e:?}", topic.name)))
    }

    /// A subscription to `topic` with the topic's QoS (not ros2-client's best-effort default).
    pub fn subscription<M: RosMessage>(&mut self, topic: &Topic<M>) -> Result<Subscription<M>, RuntimeError> {
        self.subscription_with_qos(topic, &topic.qos)
    }

    pub fn subscription_with_qos<M: RosMessage>(&mut self, topic: &Topic<M>, q: &Qos) -> Result<Subscription<M>, RuntimeError> {
        let profile = qos_profile(q);
        let t = self.dds_topic(topic, &profile)?;
        self.node
            .create_subscription(&t, Some(profile))
            .map_err(|e| RuntimeError::Dds(format!("subscription to {}: {e:?}", topic.name)))
    }

    /// A service server at `name` (relative names go under the node's namespace, `~/x` under the
    /// node) for the service whose request type is `Req` (`pkg/srv/Name_Request`).
    pub fn service_server<Req, Resp>(&mut self, name: &str) -> Result<Server<Req, Resp>, RuntimeError>
    where
        Req: RosMessage + ros2_client::Message,
        Resp: RosMessage + ros2_client::Message,
    {
        let resolved = self.names.resolve(name)?;
        let service = Name::parse(&resolved).map_err(|e| RuntimeError::Dds(format!("service {resolved}: {e:?}")))?;
        let srv_name = Req::NAME.strip_suffix("_Request").unwrap_or(Req::NAME);
        let q = qos_profile(&qos::RELIABLE);
        self.node
            .create_server(ServiceMapping::Enhanced, &service, &ServiceTypeName::new(Req::PACKAGE, srv_name), q.clone(), q)
            .map_err(|e| RuntimeError::Dds(format!("service {resolved}: {e:?}")))
    }

    /// A std_srvs/Trigger server at `name`.
    pub fn trigger_server(&mut self, name: &str) -> Result<Server<Trigger_Request, Trigger_Response>, RuntimeError> {
        self.service_server(name)
    }

    /// Topics discovered so far (ours and remote), with ROS names and types, sorted.
    pub fn discovered_topics(&self) -> Vec<DiscoveredTopic> {
        let mut out: Vec<DiscoveredTopic> = self
            .context
            .discovered_topics()
            .into_iter()
            .filter_map(|t| {
                let name = t.name.strip_prefix("rt")?.to_string();
                let type_name = registry::from_dds_type_name(&t.type_name).unwrap_or(t.type_name);
                Some(DiscoveredTopic { name, type_name })
            })
            .collect();
        out.sort();
        out.dedup();
        // ros2-client declares its own /clock reader with the wrong type (builtin_interfaces/Time),
        // in every process, so it is "discovered" at once, before any real publisher. No ROS 2
        // node publishes that type on /clock (rosgraph_msgs/Clock is the type), and recorders and
        // `topic list` would be misled by it; the real /clock shows up when its publisher does.
        out.retain(|t| !(t.name == "/clock" && t.type_name == "builtin_interfaces/msg/Time"));
        out
    }

    /// The underlying ros2-client node, for what this wrapper does not cover.
    pub fn inner(&mut self) -> &mut Node {
        &mut self.node
    }

    /// A handle for `/rosout` records.
    pub fn logging_handle(&self) -> ros2_client::dds::NodeLoggingHandle {
        self.node.logging_handle()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_ids_as_ros_reads_them() {
        assert_eq!(domain_id_from(None).unwrap(), 0);
        assert_eq!(domain_id_from(Some(" 42 ")).unwrap(), 42);
        assert!(domain_id_from(Some("233")).is_err());
        assert!(domain_id_from(Some("one")).unwrap_err().to_string().contains("ROS_DOMAIN_ID"));
    }

    #[test]
    fn qos_profiles_map_field_for_field() {
        let p = qos_profile(&qos::SENSOR_DATA);
        assert_eq!(p.reliability, Reliability::BestEffort);
        assert_eq!(p.history, History::KeepLast { depth: 5 });
        let p = qos_profile(&qos::LATCHED);
        assert_eq!(p.durability, Durability::TransientLocal);
        assert!(matches!(p.reliability, Reliability::Reliable { .. }));
    }
}
