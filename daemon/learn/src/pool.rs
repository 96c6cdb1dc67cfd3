//! Pool-adjacent-violators: weighted points made increasing in one coordinate (their key), each
//! pooled block at the weighted means of its points' key and value.

/// Weighted sums of one block of pooled points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Block {
    weight: f64,
    key: f64,
    value: f64,
}

impl Block {
    /// One point of weight `weight`.
    pub(crate) fn point(weight: f64, key: f64, value: f64) -> Block {
        Block {
            weight,
            key: weight * key,
            value: weight * value,
        }
    }

    /// The weighted mean key.
    pub(crate) fn key(&self) -> f64 {
        self.key / self.weight
    }

    /// The weighted mean value.
    pub(crate) fn value(&self) -> f64 {
        self.value / self.weight
    }
}

/// Appends `block` to `blocks`, pooling the last block with the one before it while its mean key
/// is below that one's plus `gap`.
pub(crate) fn push(blocks: &mut Vec<Block>, block: Block, gap: f64) {
    blocks.push(block);
    while let [.., before, last] = blocks[..] {
        if last.key() >= before.key() + gap {
            break;
        }
        blocks.pop();
        let merged = blocks.len() - 1;
        blocks[merged] = Block {
            weight: before.weight + last.weight,
            key: before.key + last.key,
            value: before.value + last.value,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn violators_pool_at_their_weighted_means() {
        // Keys 0.1, 0.5, 0.3 (weights 1, 1, 3): 0.5 and 0.3 pool at key (0.5 + 0.9) / 4 = 0.35.
        let mut blocks = Vec::new();
        for (weight, key, value) in [(1.0, 0.1, 1.0), (1.0, 0.5, 2.0), (3.0, 0.3, 4.0)] {
            push(&mut blocks, Block::point(weight, key, value), 0.0);
        }
        assert_eq!(blocks.len(), 2);
        assert_eq!((blocks[0].key(), blocks[0].value()), (0.1, 1.0));
        assert!((blocks[1].key() - 0.35).abs() < 1e-15);
        assert!((blocks[1].value() - 3.5).abs() < 1e-15);
        // A gap pools keys closer than it: 0.1 and 0.35 are 0.25 apart.
        push(&mut blocks, Block::point(1.0, 0.36, 0.0), 0.3);
        assert_eq!(blocks.len(), 1);
        assert!((blocks[0].key() - (0.1 + 1.4 + 0.36) / 6.0).abs() < 1e-15);
    }
}
