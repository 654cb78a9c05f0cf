//! For each 8-bit lane mask, the indices of its set lanes packed to the front (then zeros): the
//! permutation the AVX2 loops load to move a vector's kept lanes together (the chunked search's
//! kept candidates, the edge kernel's live hidden units).
#![cfg(target_arch = "x86_64")]

/// `LEFT_PACK[mask]`: the lanes whose bit is set in `mask`, in order, then zeros.
pub(crate) static LEFT_PACK: [[u32; 8]; 256] = {
    let mut table = [[0u32; 8]; 256];
    let mut mask = 0;
    while mask < 256 {
        let (mut lane, mut count) = (0, 0);
        while lane < 8 {
            if mask & (1 << lane) != 0 {
                table[mask][count] = lane as u32;
                count += 1;
            }
            lane += 1;
        }
        mask += 1;
    }
    table
};

#[cfg(test)]
mod tests {
    use super::LEFT_PACK;

    #[test]
    fn every_mask_lists_its_set_lanes_in_order() {
        for (mask, lanes) in LEFT_PACK.iter().enumerate() {
            let set: Vec<u32> = (0..8).filter(|lane| mask & (1 << lane) != 0).collect();
            assert_eq!(lanes[..set.len()], set[..], "mask {mask:#010b}");
            assert!(lanes[set.len()..].iter().all(|&lane| lane == 0), "mask {mask:#010b}");
        }
    }
}
