//! Uniform sampling of a triangle mesh's surface (ModelNet40 meshes to points).
//!
//! A face is chosen with probability proportional to its area (binary search
//! in the cumulative areas), then a point uniformly on it:
//! `p = v0 + u (v1 - v0) + w (v2 - v0)` with u, w uniform on [0, 1), folded to
//! `(1 - u, 1 - w)` when `u + w > 1`. Each sample carries its face's unit normal.
//! Geometry is computed in f64 (cumulative areas of big meshes need it), the
//! result is f32.

use nalgebra::Vector3;
use rand::Rng;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::{memory, parallel, random};

/// Samples per parallel chunk; chunk `c` draws from generator stream `c`,
/// so the result is the same for any number of threads.
const CHUNK: usize = 1 << 14;

/// Points sampled on a mesh, each with its face's normal and index.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceSamples {
    pub points: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub face_index: Vec<i64>,
}

/// Samples `n` points on the mesh `(vertices, faces)`, deterministic for `seed`.
pub fn sample_surface(
    vertices: &[[f64; 3]],
    faces: &[[i64; 3]],
    n: usize,
    seed: u64,
) -> Result<SurfaceSamples> {
    if faces.is_empty() {
        return Err(Error::invalid("the mesh has no faces (faces has shape (0, 3))"));
    }
    let vertex = |f: usize, k: usize| -> Result<Vector3<f64>> {
        let v = faces[f][k];
        if v < 0 || v as usize >= vertices.len() {
            return Err(Error::invalid(format!(
                "faces[{f}, {k}] = {v} is not a vertex index: the mesh has {} vertices (valid 0..{})",
                vertices.len(),
                vertices.len()
            )));
        }
        Ok(Vector3::from(vertices[v as usize]))
    };
    let per_face = || format!("sample_surface's working memory for a mesh of {} faces", faces.len());
    let mut corners = memory::try_with_capacity(faces.len(), per_face)?;
    let mut normals = memory::try_with_capacity(faces.len(), per_face)?;
    let mut cumulative = memory::try_with_capacity(faces.len(), per_face)?;
    let mut total = 0.0f64;
    for f in 0..faces.len() {
        let (a, b, c) = (vertex(f, 0)?, vertex(f, 1)?, vertex(f, 2)?);
        let (ab, ac) = (b - a, c - a);
        let cross = ab.cross(&ac);
        let doubled_area = cross.norm();
        total += doubled_area;
        cumulative.push(total);
        let normal = if doubled_area > 0.0 { cross / doubled_area } else { Vector3::zeros() };
        normals.push([normal.x as f32, normal.y as f32, normal.z as f32]);
        corners.push((a, ab, ac));
    }
    if !(total > 0.0 && total.is_finite()) {
        return Err(Error::invalid(format!(
            "the mesh's total area is {}: every face is degenerate or a vertex is not finite",
            total / 2.0
        )));
    }

    // The three outputs together, 32 bytes a sample, are checked first, so a
    // request that fits each alone but not all three is refused up front.
    let what = || format!("sample_surface: n = {n} samples (points, normals, face indices)");
    memory::check_request::<([f32; 3], [f32; 3], i64)>(n, what)?;
    let mut out = SurfaceSamples {
        points: memory::try_vec(n, [0.0; 3], what)?,
        normals: memory::try_vec(n, [0.0; 3], what)?,
        face_index: memory::try_vec(n, 0, what)?,
    };
    parallel::install(|| {
        out.points
            .par_chunks_mut(CHUNK)
            .zip(out.normals.par_chunks_mut(CHUNK))
            .zip(out.face_index.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(chunk, ((points, chunk_normals), face_index))| {
                let mut rng = random::generator(seed, chunk as u64);
                for ((p, nrm), fi) in points.iter_mut().zip(chunk_normals.iter_mut()).zip(face_index.iter_mut()) {
                    let r = rng.random::<f64>() * total;
                    // First face whose cumulative area exceeds r; zero-area faces
                    // have no width in [0, total) and are never chosen.
                    let f = cumulative.partition_point(|&c| c <= r).min(faces.len() - 1);
                    let (mut u, mut w) = (rng.random::<f64>(), rng.random::<f64>());
                    if u + w > 1.0 {
                        (u, w) = (1.0 - u, 1.0 - w);
                    }
                    let (a, ab, ac) = &corners[f];
                    let q = a + ab * u + ac * w;
                    *p = [q.x as f32, q.y as f32, q.z as f32];
                    *nrm = normals[f];
                    *fi = f as i64;
                }
            });
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit square in z = 0 (two triangles) and a 2 x 1 rectangle in z = 1:
    /// faces 2 and 3 hold two thirds of the area.
    fn two_panels() -> (Vec<[f64; 3]>, Vec<[i64; 3]>) {
        let v = vec![
            [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0], [2.0, 0.0, 1.0], [2.0, 1.0, 1.0], [0.0, 1.0, 1.0],
        ];
        let f = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
        (v, f)
    }

    #[test]
    fn faces_are_chosen_in_proportion_to_area() {
        let (v, f) = two_panels();
        let s = sample_surface(&v, &f, 60_000, 5).unwrap();
        let upper = s.face_index.iter().filter(|&&i| i >= 2).count() as f64 / 60_000.0;
        assert!((upper - 2.0 / 3.0).abs() < 0.01, "{upper}");
    }

    #[test]
    fn points_lie_on_their_face_with_its_normal() {
        let (v, f) = two_panels();
        let s = sample_surface(&v, &f, 5_000, 9).unwrap();
        for ((p, n), &fi) in s.points.iter().zip(&s.normals).zip(&s.face_index) {
            let z = if fi < 2 { 0.0 } else { 1.0 };
            assert_eq!(p[2], z);
            assert_eq!(*n, [0.0, 0.0, 1.0]);
            let width = if fi < 2 { 1.0 } else { 2.0 };
            assert!((0.0..=width).contains(&p[0]) && (0.0..=1.0).contains(&p[1]));
            // Face 0 is the triangle below the diagonal x = y of the unit square.
            if fi == 0 {
                assert!(p[0] + 1e-6 >= p[1]);
            }
        }
    }

    #[test]
    fn result_does_not_depend_on_the_thread_count() {
        let (v, f) = two_panels();
        let _pool = parallel::RESIZING.lock().unwrap_or_else(|e| e.into_inner());
        parallel::set_num_threads(1).unwrap();
        let one = sample_surface(&v, &f, 3 * CHUNK + 17, 2).unwrap();
        parallel::set_num_threads(3).unwrap();
        let three = sample_surface(&v, &f, 3 * CHUNK + 17, 2).unwrap();
        assert_eq!(one, three);
    }

    #[test]
    fn a_sample_count_beyond_the_machine_is_an_error_not_an_abort() {
        let (v, f) = two_panels();
        for n in [1usize << 40, 1 << 62, usize::MAX] {
            let err = sample_surface(&v, &f, n, 0).unwrap_err();
            assert!(matches!(err, Error::OutOfMemory { .. }), "{err:?}");
            assert!(err.to_string().contains(&format!("n = {n} samples")), "{err}");
        }
    }

    #[test]
    fn out_of_range_faces_and_degenerate_meshes_are_refused() {
        let (v, _) = two_panels();
        let err = sample_surface(&v, &[[0, 1, 8]], 10, 0).unwrap_err().to_string();
        assert!(err.contains("faces[0, 2] = 8"), "{err}");
        assert!(sample_surface(&v, &[[0, 0, 1]], 10, 0).is_err());
        assert!(sample_surface(&v, &[], 10, 0).is_err());
    }
}
