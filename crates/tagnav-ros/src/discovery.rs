//! `ros_discovery_info`: how a DDS participant tells ROS 2 tools which nodes it holds
//! (the "Node to Participant mapping" design, rmw_dds_common), so that `ros2 node list`
//! and `ros2 node info` show the node. Facts used (ros2/rmw_dds_common, msg/*.msg):
//!
//! ```text
//! DDS topic  ros_discovery_info (no "rt" prefix)
//! DDS type   rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_
//! QoS        reliable, transient local, keep last 1
//! ParticipantEntitiesInfo = Gid gid, NodeEntitiesInfo[] node_entities_info_seq
//! NodeEntitiesInfo        = string<=256 node_namespace, string<=256 node_name,
//!                           Gid[] reader_gid_seq, Gid[] writer_gid_seq
//! Gid                     = Humble: char[24] data; Iron and later: uint8[16] data
//! ```
//!
//! A gid is the entity's RTPS GUID (12-byte prefix, 4-byte entity id), zero-padded in
//! Humble's 24 bytes. The size differs between distributions, so the node is listed by the
//! distribution it announces for ([`GidSize`]).

use tagnav_io::ros::{CdrReader, CdrWriter};
use tagnav_io::IoError;

/// Which ROS 2 distributions' `Gid` the announcement uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GidSize {
    /// 16 bytes: Iron, Jazzy, Kilted, Rolling.
    #[default]
    Jazzy,
    /// 24 bytes: Humble.
    Humble,
}

impl GidSize {
    /// The bytes of a gid.
    pub fn bytes(self) -> usize {
        match self {
            GidSize::Jazzy => 16,
            GidSize::Humble => 24,
        }
    }
}

/// An entity's gid: its GUID's 16 bytes (padded to the [`GidSize`] when written).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gid(pub [u8; 16]);

/// One node of a participant and its endpoints.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeEntitiesInfo {
    /// The node's namespace (`/` for the root).
    pub node_namespace: String,
    /// The node's name.
    pub node_name: String,
    /// Its readers' gids.
    pub reader_gid_seq: Vec<Gid>,
    /// Its writers' gids.
    pub writer_gid_seq: Vec<Gid>,
}

/// `rmw_dds_common/msg/ParticipantEntitiesInfo` for gids of [`GidSize`] `size`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParticipantEntitiesInfo {
    /// The gid size written and read.
    pub size: GidSize,
    /// The participant's gid.
    pub gid: Gid,
    /// Its nodes.
    pub node_entities_info_seq: Vec<NodeEntitiesInfo>,
}

/// The DDS topic of the announcements (not a ROS topic: no `rt` prefix).
pub const DISCOVERY_TOPIC: &str = "ros_discovery_info";
/// Its DDS type.
pub const DISCOVERY_TYPE: &str = "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_";

fn write_gid(w: &mut CdrWriter, g: &Gid, size: GidSize) {
    for k in 0..size.bytes() {
        w.push_u8(g.0.get(k).copied().unwrap_or(0));
    }
}

fn read_gid(r: &mut CdrReader<'_>, size: GidSize) -> Result<Gid, IoError> {
    let mut g = [0u8; 16];
    for k in 0..size.bytes() {
        let b = r.read_u8()?;
        if let Some(slot) = g.get_mut(k) {
            *slot = b;
        }
    }
    Ok(Gid(g))
}

impl ParticipantEntitiesInfo {
    /// The CDR body (with the encapsulation header), as [`tagnav_io::to_cdr`] would give.
    pub fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        write_gid(&mut w, &self.gid, self.size);
        w.push_seq_len(self.node_entities_info_seq.len());
        for n in &self.node_entities_info_seq {
            w.push_string(&n.node_namespace);
            w.push_string(&n.node_name);
            for seq in [&n.reader_gid_seq, &n.writer_gid_seq] {
                w.push_seq_len(seq.len());
                for g in seq {
                    write_gid(&mut w, g, self.size);
                }
            }
        }
        w.into_bytes()
    }

    /// Reads an announcement with gids of `size` from CDR bytes (encapsulation header first).
    pub fn from_cdr(bytes: &[u8], size: GidSize) -> Result<ParticipantEntitiesInfo, IoError> {
        let mut r = CdrReader::new(bytes, "rmw_dds_common/msg/ParticipantEntitiesInfo")?;
        let gid = read_gid(&mut r, size)?;
        let n = r.read_seq_len(8 + 8)?;
        let mut nodes = Vec::with_capacity(n);
        for _ in 0..n {
            let node_namespace = r.read_string()?;
            let node_name = r.read_string()?;
            let mut seqs = [Vec::new(), Vec::new()];
            for seq in &mut seqs {
                let k = r.read_seq_len(size.bytes())?;
                for _ in 0..k {
                    seq.push(read_gid(&mut r, size)?);
                }
            }
            let [reader_gid_seq, writer_gid_seq] = seqs;
            nodes.push(NodeEntitiesInfo {
                node_namespace,
                node_name,
                reader_gid_seq,
                writer_gid_seq,
            });
        }
        Ok(ParticipantEntitiesInfo {
            size,
            gid,
            node_entities_info_seq: nodes,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn announcements_have_the_layout_of_each_distribution() {
        let g = |b: u8| Gid([b; 16]);
        for size in [GidSize::Jazzy, GidSize::Humble] {
            let m = ParticipantEntitiesInfo {
                size,
                gid: g(1),
                node_entities_info_seq: vec![NodeEntitiesInfo {
                    node_namespace: "/robot1".into(),
                    node_name: "tagnav".into(),
                    reader_gid_seq: vec![g(2), g(3)],
                    writer_gid_seq: vec![g(4)],
                }],
            };
            let bytes = m.to_cdr();
            let n = size.bytes();
            // header, the gid's bytes, then the node count (aligned to 4)
            assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
            assert_eq!(&bytes[4..20], &[1; 16]);
            assert!(bytes[20..4 + n].iter().all(|b| *b == 0));
            assert_eq!(&bytes[4 + n..8 + n], &[1, 0, 0, 0]);
            // ns "/robot1" (4 + 8 bytes), name "tagnav" (4 + 7, pad 1), 2 readers, 1 writer
            let expected = 4 + n + 4 + 12 + 11 + 1 + 4 + 2 * n + 4 + n;
            assert_eq!(bytes.len(), expected);
            assert_eq!(ParticipantEntitiesInfo::from_cdr(&bytes, size).unwrap(), m);
        }
    }
}
