//! The segmentation's connected pieces: a part is one piece (or a few, where something in
//! front splits it), while what a network mistakes for it elsewhere in the view — a tray's
//! pale wall, a box's bright edge — is a separate, usually smaller one. Left in, such a piece
//! widens the crop around the part and votes keypoints from pixels that are not on it.

/// Keeps the 8-connected pieces of `fg` (`width`×`height`, row-major) with at least
/// `keep_fraction` of the largest piece's pixels; clears the rest. Returns the pixels kept.
pub fn keep_main_pieces(fg: &mut [bool], width: usize, height: usize, keep_fraction: f64) -> usize {
    debug_assert_eq!(fg.len(), width * height);
    let mut label = vec![0u32; fg.len()];
    let mut sizes = vec![0usize]; // label 0: background
    let mut stack = Vec::new();
    for start in 0..fg.len() {
        if !fg[start] || label[start] != 0 {
            continue;
        }
        let id = sizes.len() as u32;
        let mut size = 0;
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            size += 1;
            let (x, y) = ((i % width) as i64, (i / width) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                        continue;
                    }
                    let j = ny as usize * width + nx as usize;
                    if fg[j] && label[j] == 0 {
                        label[j] = id;
                        stack.push(j);
                    }
                }
            }
        }
        sizes.push(size);
    }
    let largest = sizes.iter().copied().max().unwrap_or(0);
    let keep: Vec<bool> = sizes
        .iter()
        .enumerate()
        .map(|(id, &s)| id > 0 && s as f64 >= keep_fraction * largest as f64)
        .collect();
    let mut kept = 0;
    for (f, &l) in fg.iter_mut().zip(&label) {
        *f = *f && keep[l as usize];
        kept += usize::from(*f);
    }
    kept
}

/// The share of the largest piece a second piece needs to stay: a part split by an occluder
/// keeps both halves, a stray patch under a quarter of its size goes.
pub const KEEP_FRACTION: f64 = 0.25;

#[cfg(test)]
mod tests {
    use super::*;

    fn square(fg: &mut [bool], w: usize, x0: usize, y0: usize, side: usize) {
        for y in y0..y0 + side {
            for x in x0..x0 + side {
                fg[y * w + x] = true;
            }
        }
    }

    #[test]
    fn a_stray_patch_goes_and_a_split_part_stays_whole() {
        let (w, h) = (64, 48);
        let mut fg = vec![false; w * h];
        square(&mut fg, w, 10, 10, 12); // the part, 144 px
        square(&mut fg, w, 50, 30, 5); // a stray patch, 25 px
        fg[47 * w + 63] = true; // and a speck in the corner
        assert_eq!(keep_main_pieces(&mut fg, w, h, KEEP_FRACTION), 144);
        assert!(!fg[32 * w + 52] && !fg[47 * w + 63] && fg[15 * w + 15]);
        // The part cut in two by something in front: both halves stay.
        let mut split = vec![false; w * h];
        square(&mut split, w, 10, 10, 8);
        square(&mut split, w, 20, 10, 7);
        assert_eq!(keep_main_pieces(&mut split, w, h, KEEP_FRACTION), 64 + 49);
        // Diagonal neighbours are one piece; nothing set stays nothing.
        let mut diagonal = vec![false; w * h];
        for i in 0..10 {
            diagonal[(5 + i) * w + 5 + i] = true;
        }
        diagonal[40 * w + 40] = true;
        assert_eq!(keep_main_pieces(&mut diagonal, w, h, KEEP_FRACTION), 10);
        let mut empty = vec![false; w * h];
        assert_eq!(keep_main_pieces(&mut empty, w, h, KEEP_FRACTION), 0);
    }
}
