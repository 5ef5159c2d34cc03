//! Self- and environment-collision checks with `parry3d` convex hulls.
//!
//! Which pairs are checked follows MoveIt's usual defaults: two links are
//! never checked when they are joined by one joint, when no movable joint
//! lies between them (their relative pose never changes), or when they already
//! touch in the rig's power-on configuration (geometry that overlaps by
//! design, such as a shoulder ball inside the torso).

use glam::{DAffine3, DQuat, DVec3, Quat, Vec3};
use parry3d::math::Pose;
use parry3d::shape::{ConvexPolyhedron, Shape};
use std::sync::Arc;

use crate::robot::RobotModel;

/// A static obstacle of the scene (wall, floor, box), world frame.
#[derive(Clone)]
pub struct Obstacle {
    /// Name used in fault reports.
    pub name: String,
    /// Pose of the hull in the world (URDF root) frame.
    pub world_from_hull: DAffine3,
    /// The hull.
    pub hull: Arc<ConvexPolyhedron>,
    /// Centre of the hull's world-frame bounding box (metres).
    pub aabb_centre: DVec3,
    /// Half extents of that box (metres).
    pub aabb_half_extents: DVec3,
}

impl Obstacle {
    /// An obstacle from a hull placed in the world.
    pub fn new(name: String, world_from_hull: DAffine3, hull: Arc<ConvexPolyhedron>) -> Self {
        let aabb = hull.compute_aabb(&to_pose(&world_from_hull));
        let (lo, hi) = (aabb.mins.as_dvec3(), aabb.maxs.as_dvec3());
        Self {
            name,
            world_from_hull,
            hull,
            aabb_centre: (lo + hi) * 0.5,
            aabb_half_extents: (hi - lo) * 0.5,
        }
    }
}

/// The pairs to test, fixed when the simulator is built.
pub struct CollisionChecker {
    link_pairs: Vec<(usize, usize)>,
    obstacle_pairs: Vec<(usize, usize)>,
    obstacles: Vec<Obstacle>,
}

fn to_pose(a: &DAffine3) -> Pose {
    let q = DQuat::from_mat3(&a.matrix3).normalize();
    Pose::from_parts(
        Vec3::new(
            a.translation.x as f32,
            a.translation.y as f32,
            a.translation.z as f32,
        ),
        Quat::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32),
    )
}

/// Index of the nearest movable joint above a link (`None`: rigid to root).
fn moving_ancestor(robot: &RobotModel, mut link: usize) -> Option<usize> {
    while let Some(j) = robot.links[link].parent_joint {
        if robot.joints[j].is_movable() {
            return Some(j);
        }
        link = robot.joints[j].parent;
    }
    None
}

impl CollisionChecker {
    /// Builds the pair lists for `robot` with `obstacles`, excluding pairs
    /// that collide at `reference_poses` (link poses in the world frame).
    pub fn new(robot: &RobotModel, obstacles: Vec<Obstacle>, reference_poses: &[DAffine3]) -> Self {
        let n = robot.links.len();
        let ancestors: Vec<Option<usize>> = (0..n).map(|l| moving_ancestor(robot, l)).collect();
        let mut checker = Self {
            link_pairs: Vec::new(),
            obstacle_pairs: Vec::new(),
            obstacles,
        };
        for a in 0..n {
            if robot.links[a].colliders.is_empty() {
                continue;
            }
            for b in a + 1..n {
                if robot.links[b].colliders.is_empty()
                    || robot.adjacent(a, b)
                    || ancestors[a] == ancestors[b]
                {
                    continue;
                }
                if !checker.links_touch(robot, reference_poses, a, b) {
                    checker.link_pairs.push((a, b));
                }
            }
            if ancestors[a].is_some() {
                for o in 0..checker.obstacles.len() {
                    if !checker.link_touches_obstacle(robot, reference_poses, a, o) {
                        checker.obstacle_pairs.push((a, o));
                    }
                }
            }
        }
        checker
    }

    fn links_touch(&self, robot: &RobotModel, poses: &[DAffine3], a: usize, b: usize) -> bool {
        for ca in &robot.links[a].colliders {
            let wa = poses[a] * ca.link_from_hull;
            let centre_a = wa.transform_point3(ca.bound_centre);
            let pa = to_pose(&wa);
            for cb in &robot.links[b].colliders {
                // Bounding spheres first: most pairs are far apart.
                let wb = poses[b] * cb.link_from_hull;
                let reach = ca.bound_radius + cb.bound_radius;
                if centre_a.distance_squared(wb.transform_point3(cb.bound_centre)) > reach * reach {
                    continue;
                }
                let pb = to_pose(&(poses[b] * cb.link_from_hull));
                if parry3d::query::intersection_test(&pa, &*ca.hull, &pb, &*cb.hull)
                    .is_ok_and(|i| i.intersecting)
                {
                    return true;
                }
            }
        }
        false
    }

    fn link_touches_obstacle(
        &self,
        robot: &RobotModel,
        poses: &[DAffine3],
        a: usize,
        o: usize,
    ) -> bool {
        let ob = &self.obstacles[o];
        let po = to_pose(&ob.world_from_hull);
        robot.links[a].colliders.iter().any(|c| {
            let wa = poses[a] * c.link_from_hull;
            // Bounding sphere against the obstacle's (static) bounding box.
            let centre = wa.transform_point3(c.bound_centre);
            let gap = (centre - ob.aabb_centre).abs() - ob.aabb_half_extents;
            if gap.max(DVec3::ZERO).length() > c.bound_radius {
                return false;
            }
            let pa = to_pose(&wa);
            parry3d::query::intersection_test(&pa, &*c.hull, &po, &*ob.hull)
                .is_ok_and(|i| i.intersecting)
        })
    }

    /// The first colliding pair at `poses` (world frame link poses), as the
    /// names of the two bodies.
    pub fn first_collision(
        &self,
        robot: &RobotModel,
        poses: &[DAffine3],
    ) -> Option<(String, String)> {
        for &(a, b) in &self.link_pairs {
            if self.links_touch(robot, poses, a, b) {
                return Some((robot.links[a].name.clone(), robot.links[b].name.clone()));
            }
        }
        for &(a, o) in &self.obstacle_pairs {
            if self.link_touches_obstacle(robot, poses, a, o) {
                return Some((robot.links[a].name.clone(), self.obstacles[o].name.clone()));
            }
        }
        None
    }

    /// Number of link–link and link–obstacle pairs tested per step.
    pub fn pair_count(&self) -> usize {
        self.link_pairs.len() + self.obstacle_pairs.len()
    }
}
