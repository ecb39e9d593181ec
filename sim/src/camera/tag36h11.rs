//! The AprilTag 36h11 family: code words and bit layout, and the 10 x 10 cell texture of a tag.
//!
//! Provenance: the code words (the first [`N_CODES`] of the family's 587, in the official order of
//! AprilTag 3) and the bit coordinates are copied from `tag36h11.c` of the AprilTag library,
//! Copyright (C) 2013-2016, The Regents of The University of Michigan, BSD 2-Clause License
//! (redistributions of source code must retain this notice). The texture is built exactly as that
//! library's `apriltag_to_image` does: a 10 x 10 grid of cells, an outer ring of white cells, a
//! ring of black cells (the "border", 8 cells wide, whose outer edge is the tag size), and 36 data
//! cells, white where the code word's bit is set, read most significant bit first.

/// Number of code words of tag36h11 kept here (ids `0..N_CODES`).
pub const N_CODES: usize = 32;

/// Cells across the whole tag including the white quiet ring (`total_width` of the family).
pub const TOTAL_WIDTH_CELLS: usize = 10;

/// Cells across the black border square; its outer edge is what "tag size" measures.
pub const BORDER_WIDTH_CELLS: usize = 8;

/// Number of data bits.
pub const N_BITS: usize = 36;

/// Code words of ids `0..N_CODES` (36 bits each, bit 35 is data cell 0).
pub const CODES: [u64; N_CODES] = [
    0x0000000d7e00984b,
    0x0000000dda664ca7,
    0x0000000dc4a1c821,
    0x0000000e17b470e9,
    0x0000000ef91d01b1,
    0x0000000f429cdd73,
    0x000000005da29225,
    0x00000001106cba43,
    0x0000000223bed79d,
    0x000000021f51213c,
    0x000000033eb19ca6,
    0x00000003f76eb0f8,
    0x0000000469a97414,
    0x000000045dcfe0b0,
    0x00000004a6465f72,
    0x000000051801db96,
    0x00000005eb946b4e,
    0x000000068a7cc2ec,
    0x00000006f0ba2652,
    0x000000078765559d,
    0x000000087b83d129,
    0x000000086cc4a5c5,
    0x00000008b64df90f,
    0x00000009c577b611,
    0x0000000a3810f2f5,
    0x0000000af4d75b83,
    0x0000000b59a03fef,
    0x0000000bb1096f85,
    0x0000000d1b92fc76,
    0x0000000d0dd509d2,
    0x0000000e2cfda160,
    0x00000002ff497c63,
];

/// Column of data cell i, counted from the outer edge of the black border (`bit_x`).
pub const BIT_X: [u8; N_BITS] =
    [1, 2, 3, 4, 5, 2, 3, 4, 3, 6, 6, 6, 6, 6, 5, 5, 5, 4, 6, 5, 4, 3, 2, 5, 4, 3, 4, 1, 1, 1, 1, 1, 2, 2, 2, 3];

/// Row of data cell i, counted from the outer edge of the black border (`bit_y`).
pub const BIT_Y: [u8; N_BITS] =
    [1, 1, 1, 1, 1, 2, 2, 2, 3, 1, 2, 3, 4, 5, 2, 3, 4, 3, 6, 6, 6, 6, 6, 5, 5, 5, 4, 6, 5, 4, 3, 2, 5, 4, 3, 4];

/// The tag's cells: bit `row * 10 + col` is set where the cell is white; col grows along the
/// printed image's x (to the right), row along its y (downwards), both from the outer corner of
/// the white ring. `None` if `id` is not one of the ids kept here (`id >= N_CODES`).
pub fn texture(id: u32) -> Option<u128> {
    let code = *CODES.get(id as usize)?;
    let mut cells = 0u128;
    let w = TOTAL_WIDTH_CELLS;
    // White quiet ring (outermost cells).
    for i in 0..w {
        for (r, c) in [(0, i), (w - 1, i), (i, 0), (i, w - 1)] {
            cells |= 1u128 << (r * w + c);
        }
    }
    let start = (TOTAL_WIDTH_CELLS - BORDER_WIDTH_CELLS) / 2;
    for i in 0..N_BITS {
        if code & (1u64 << (N_BITS - 1 - i)) != 0 {
            let r = BIT_Y[i] as usize + start;
            let c = BIT_X[i] as usize + start;
            cells |= 1u128 << (r * w + c);
        }
    }
    Some(cells)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_has_white_ring_black_border_and_the_code_bits() {
        let cells = texture(0).expect("id 0 exists");
        let white = |r: usize, c: usize| cells & (1u128 << (r * 10 + c)) != 0;
        for i in 0..10 {
            assert!(white(0, i) && white(9, i) && white(i, 0) && white(i, 9));
        }
        for i in 1..9 {
            assert!(!white(1, i) && !white(8, i) && !white(i, 1) && !white(i, 8));
        }
        // 64 ring cells, 36 data cells: the white count is 36 ring + popcount(code).
        assert_eq!(cells.count_ones(), 36 + CODES[0].count_ones());
        assert!(texture(N_CODES as u32).is_none());
    }

    #[test]
    fn data_cells_are_distinct_and_inside_the_border() {
        let mut seen = [[false; 8]; 8];
        for i in 0..N_BITS {
            let (x, y) = (BIT_X[i] as usize, BIT_Y[i] as usize);
            assert!((1..7).contains(&x) && (1..7).contains(&y));
            assert!(!seen[y][x]);
            seen[y][x] = true;
        }
    }
}
