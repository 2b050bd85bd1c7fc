//! Reading an MCAP log back with the `mcap` crate and the checks the sim's
//! and the bridge's files share (`#[path]`-included by the tests).

use std::collections::BTreeMap;

use quadcore::model::default_robot::DEFAULT_ROBOT_URDF;
use serde_json::Value;

/// The scratch folder of one test (removed by the test when it passes).
pub fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("quadctl-log-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// The channels every MCAP log has (the bridge adds `/link`).
pub const CHANNELS: [&str; 8] = [
    "/robot_description",
    "/joint_states",
    "/tf",
    "/contact_forces",
    "/command",
    "/estimator",
    "/plan",
    "/markers",
];

/// Each topic's messages: (log time, publish time, JSON).
pub type Topics = BTreeMap<String, Vec<(u64, u64, Value)>>;

pub fn read_mcap(bytes: &[u8]) -> Topics {
    let mut topics = Topics::new();
    for m in mcap::MessageStream::new(bytes).expect("an MCAP file") {
        let m = m.expect("a readable message");
        assert_eq!(m.channel.message_encoding, "json", "{}", m.channel.topic);
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema", "{}", m.channel.topic);
        let v: Value = serde_json::from_slice(&m.data).expect("a JSON message");
        topics
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.publish_time, v));
    }
    topics
}

pub fn stamp_ns(v: &Value) -> u64 {
    v["sec"].as_u64().expect("sec") * 1_000_000_000 + v["nsec"].as_u64().expect("nsec")
}

/// Every URDF link is a frame of the transform tree, so the 3D panel can
/// place each of the robot's parts.
pub fn assert_every_link_is_a_frame(tf: &Value) {
    let urdf = urdf_rs::read_from_string(DEFAULT_ROBOT_URDF).expect("the URDF");
    let children: Vec<&str> = tf["transforms"]
        .as_array()
        .expect("transforms")
        .iter()
        .map(|t| t["child_frame_id"].as_str().expect("child"))
        .collect();
    for link in &urdf.links {
        assert!(
            children.contains(&link.name.as_str()),
            "link {} has no transform",
            link.name
        );
    }
    for leg in ["LF", "RF", "LH", "RH"] {
        assert!(children.contains(&format!("{leg}_contact").as_str()));
    }
}

/// What both the sim's and the bridge's files hold, whatever the clock.
/// Returns the `/joint_states` log times.
pub fn check_common(topics: &Topics, ticks: usize) -> Vec<u64> {
    let joints = &topics["/joint_states"];
    assert_eq!(joints.len(), ticks, "one joint state per logged tick");
    for t in [
        "/tf",
        "/contact_forces",
        "/command",
        "/estimator",
        "/markers",
    ] {
        assert_eq!(topics[t].len(), ticks, "{t}: one message per tick");
    }
    assert!(!topics["/robot_description"].is_empty());
    assert_eq!(
        topics["/robot_description"][0].2["data"].as_str(),
        Some(DEFAULT_ROBOT_URDF)
    );
    let names = quadcore::model::default_robot::default_robot().joint_names();
    let times: Vec<u64> = joints.iter().map(|m| m.0).collect();
    for (log_time, _, v) in joints {
        assert_eq!(stamp_ns(&v["timestamp"]), *log_time, "timestamp = log time");
        let got: Vec<&str> = v["name"]
            .as_array()
            .expect("names")
            .iter()
            .map(|n| n.as_str().expect("a name"))
            .collect();
        assert_eq!(got, names);
        for field in ["position", "velocity", "effort"] {
            let xs = v[field].as_array().expect(field);
            assert_eq!(xs.len(), 12, "{field}");
            assert!(
                xs.iter().all(|x| x.as_f64().is_some_and(f64::is_finite)),
                "{field}"
            );
        }
    }
    assert!(
        times.windows(2).all(|w| w[0] <= w[1]),
        "log times never go back"
    );
    // The base frame of the transform tree is where the base state says.
    for k in [0, ticks / 2, ticks - 1] {
        let tf = &topics["/tf"][k].2;
        let base = &tf["transforms"][0];
        assert_eq!(base["parent_frame_id"], "world");
        assert_eq!(base["translation"], topics["/estimator"][k].2["position"]);
        assert_eq!(stamp_ns(&base["timestamp"]), times[k]);
    }
    assert_every_link_is_a_frame(&topics["/tf"][0].2);
    let plan = &topics["/plan"];
    assert!(!plan.is_empty(), "the plan is drawn");
    let ids: Vec<&str> = plan[0].2["entities"]
        .as_array()
        .expect("entities")
        .iter()
        .map(|e| e["id"].as_str().expect("id"))
        .collect();
    assert_eq!(
        ids,
        [
            "com_path",
            "zmp_planned",
            "support_polygons",
            "footholds",
            "swing_paths"
        ]
    );
    let com = &plan[0].2["entities"][0]["lines"][0]["points"];
    assert!(com.as_array().is_some_and(|p| p.len() >= 2), "a CoM path");
    times
}
