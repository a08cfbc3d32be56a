//! Partial occlusion must never give a wrong id.

use super::checks::*;
use super::scene::*;
use super::*;
use tagnav_core::{Rng, TagFamilyKind};

#[test]
fn partial_occlusion_never_gives_a_wrong_id() {
    let mut rng = Rng::new(99);
    let mut det = detector(&[TagFamilyKind::Tag36h11], 2.0);
    let fam = TagFamilyKind::Tag36h11.family();
    let mut corner_found = 0;
    let trials = 12;
    for trial in 0..trials {
        let id = rng.below(fam.ncodes() as u64) as u32;
        let tag = Placed {
            family: TagFamilyKind::Tag36h11,
            id,
            homography: pose_homography(
                120.0,
                rng.range(-0.5, 0.5),
                rng.range(-0.5, 0.5),
                rng.range(-3.1, 3.1),
                320.0,
                240.0,
            ),
        };
        let code = fam.code(id).unwrap();

        // (a) one data bit covered by a patch of the opposite colour: corrected, right id.
        let bit = rng.below(u64::from(fam.nbits)) as usize;
        let (cx, cy) = fam.bit_cell(bit).unwrap();
        let white = (code >> (fam.nbits as usize - 1 - bit)) & 1 == 1;
        let mut c = Canvas::new(W, H, 140.0);
        c.draw_tag(&tag, 20.0, 235.0);
        c.fill_quad(
            cell_quad(
                &tag,
                cx as f64,
                cy as f64,
                cx as f64 + 1.0,
                cy as f64 + 1.0,
                0.05,
            ),
            if white { 20.0 } else { 235.0 },
        );
        c.blur(0.6);
        c.noise(&mut rng, 2.0);
        let dets = det.detect(&c.to_image()).unwrap();
        assert_no_wrong_ids(&dets, std::slice::from_ref(&tag), "one covered bit");
        let d = dets
            .iter()
            .find(|d| d.id == id)
            .unwrap_or_else(|| panic!("trial {trial}: one flipped bit not corrected"));
        assert!(
            d.hamming >= 1,
            "trial {trial}: a flipped bit must show in the hamming distance"
        );

        // (b) a 2x2-cell grey patch over the data: right id or nothing.
        let (px, py) = (2.0 + rng.below(5) as f64, 2.0 + rng.below(5) as f64);
        let mut c = Canvas::new(W, H, 140.0);
        c.draw_tag(&tag, 20.0, 235.0);
        c.fill_quad(cell_quad(&tag, px, py, px + 2.0, py + 2.0, 0.0), 128.0);
        c.noise(&mut rng, 2.0);
        let dets = det.detect(&c.to_image()).unwrap();
        assert_only_id(&dets, &tag, "grey patch");

        // (c) one corner of the tag covered by a dark blob (a thumb): may be missed, never
        // a wrong id.
        let corner = rng.below(4) as usize;
        let (c0, r0) = [(0.0, 7.0), (7.0, 7.0), (7.0, 0.0), (0.0, 0.0)][corner];
        let mut c = Canvas::new(W, H, 140.0);
        c.draw_tag(&tag, 20.0, 235.0);
        c.fill_quad(
            cell_quad(&tag, c0 - 0.5, r0 - 0.5, c0 + 3.0, r0 + 3.0, 0.0),
            60.0,
        );
        c.noise(&mut rng, 2.0);
        let dets = det.detect(&c.to_image()).unwrap();
        assert_only_id(&dets, &tag, "covered corner");
        corner_found += usize::from(dets.iter().any(|d| d.id == id));
    }
    println!("covered corner: found {corner_found}/{trials} (allowed to fail; no wrong ids)");
}
