//! `visualization_msgs`: RViz markers (Humble's Marker, with texture and mesh fields).

use super::builtin::{ColorRGBA, Duration, Header};
use super::geometry::{Point, Pose, Vector3};
use super::sensor::CompressedImage;

ros_message! {
    /// `visualization_msgs/msg/UVCoordinate`: a texture coordinate.
    #[derive(Debug, Clone, Copy, PartialEq, Default)]
    pub struct UVCoordinate = "visualization_msgs/msg/UVCoordinate", t_uv!();
    {
        /// u.
        u: f32,
        /// v.
        v: f32,
    }
}

ros_message! {
    /// `visualization_msgs/msg/MeshFile`: an embedded mesh file.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct MeshFile = "visualization_msgs/msg/MeshFile", t_mesh_file!();
    {
        /// The file's name (its extension tells the format).
        filename: String,
        /// The file's bytes.
        data: Vec<u8>,
    }
}

ros_message! {
    /// `visualization_msgs/msg/Marker`: one shape for RViz.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct Marker = "visualization_msgs/msg/Marker", concat!(t_marker!(), d_marker!());
    {
        /// Stamp and frame of the pose.
        header: Header,
        /// Namespace; with `id` it names the marker.
        ns: String,
        /// Id within the namespace.
        id: i32,
        /// Shape: one of the `Marker::*` type constants.
        r#type: i32,
        /// [`Marker::ADD`], [`Marker::DELETE`] or [`Marker::DELETEALL`].
        action: i32,
        /// Pose of the shape in `header.frame_id`.
        pose: Pose,
        /// Size (m) along the shape's axes.
        scale: Vector3,
        /// Colour of the whole shape.
        color: ColorRGBA,
        /// How long the marker lives (0: forever).
        lifetime: Duration,
        /// True to keep the marker attached to its frame as the frame moves.
        frame_locked: bool,
        /// Points of line strips, lists, point sets and triangle lists.
        points: Vec<Point>,
        /// Per-point colours (empty or one per point).
        colors: Vec<ColorRGBA>,
        /// Texture resource URI (mesh markers).
        texture_resource: String,
        /// Embedded texture.
        texture: CompressedImage,
        /// Texture coordinates, one per point.
        uv_coordinates: Vec<UVCoordinate>,
        /// Text of `TEXT_VIEW_FACING` markers.
        text: String,
        /// Mesh resource URI of `MESH_RESOURCE` markers.
        mesh_resource: String,
        /// Embedded mesh.
        mesh_file: MeshFile,
        /// True to use the mesh's own materials.
        mesh_use_embedded_materials: bool,
    }
}

impl Marker {
    /// An arrow.
    pub const ARROW: i32 = 0;
    /// A box.
    pub const CUBE: i32 = 1;
    /// A sphere (ellipsoid by `scale`).
    pub const SPHERE: i32 = 2;
    /// A cylinder.
    pub const CYLINDER: i32 = 3;
    /// A polyline through `points`.
    pub const LINE_STRIP: i32 = 4;
    /// Segments between pairs of `points`.
    pub const LINE_LIST: i32 = 5;
    /// A box at each point.
    pub const CUBE_LIST: i32 = 6;
    /// A sphere at each point.
    pub const SPHERE_LIST: i32 = 7;
    /// A square dot at each point.
    pub const POINTS: i32 = 8;
    /// Text facing the viewer.
    pub const TEXT_VIEW_FACING: i32 = 9;
    /// A mesh.
    pub const MESH_RESOURCE: i32 = 10;
    /// Triangles from triples of `points`.
    pub const TRIANGLE_LIST: i32 = 11;
    /// Add or replace the marker.
    pub const ADD: i32 = 0;
    /// Same as [`Marker::ADD`].
    pub const MODIFY: i32 = 0;
    /// Delete the marker `ns`/`id`.
    pub const DELETE: i32 = 2;
    /// Delete every marker (of this namespace, in newer RViz).
    pub const DELETEALL: i32 = 3;
}

ros_message! {
    /// `visualization_msgs/msg/MarkerArray`.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct MarkerArray = "visualization_msgs/msg/MarkerArray", concat!(
        t_marker_array!(),
        dep!("visualization_msgs/Marker", t_marker!()),
        d_marker!()
    );
    {
        /// The markers.
        markers: Vec<Marker>,
    }
}
