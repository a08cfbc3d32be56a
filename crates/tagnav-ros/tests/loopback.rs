#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Two nodes of one process find each other and exchange a message, typed end to end
//! (loopback only; bounded by a 20 s deadline).

use std::time::{Duration, Instant};
use tagnav_io::ros::msg::{Header, TFMessage, Time, Transform, TransformStamped};
use tagnav_ros::{Node, NodeConfig, QosProfile};

#[test]
fn a_message_crosses_from_one_node_to_another() {
    // a domain of its own, so that other tests and ROS machines do not interfere
    let config = NodeConfig {
        domain: 97,
        namespace: "/loop".into(),
        interfaces: vec![std::net::Ipv4Addr::LOCALHOST.into()],
    };
    let a = Node::new(config.clone()).unwrap();
    let b = Node::new(config).unwrap();
    let tx = a.publish::<TFMessage>("tf", QosProfile::Default).unwrap();
    let mut rx = b.subscribe::<TFMessage>("tf", QosProfile::Default).unwrap();
    assert_eq!(tx.topic(), "/loop/tf");
    let msg = TFMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp: Time {
                    sec: 12,
                    nanosec: 5,
                },
                frame_id: "map".into(),
            },
            child_frame_id: "odom".into(),
            transform: Transform::default(),
        }],
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        assert!(Instant::now() < deadline, "no message within 20 s");
        tx.send(&msg).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        if let Some(got) = rx.take() {
            assert_eq!(got.unwrap().message, msg);
            break;
        }
    }
}
