//! A per-thread pool of value-table buffers: inference builds many tables of the same size,
//! and fresh multi-megabyte allocations cost a page fault per page.

thread_local! {
    /// Value-table buffers of dropped tables: inference builds many tables of the same size,
    /// and fresh multi-megabyte allocations cost a page fault per page.
    static BUFFERS: std::cell::RefCell<Vec<Vec<f64>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A buffer of `len` values (contents unspecified).
pub(super) fn take_buffer(len: usize) -> Vec<f64> {
    // The smallest pooled buffer that is long enough (no refill), else the longest one.
    let mut v = BUFFERS
        .with(|b| {
            let mut b = b.borrow_mut();
            let fit = (0..b.len())
                .filter(|&i| b[i].len() >= len)
                .min_by_key(|&i| b[i].len())
                .or_else(|| (0..b.len()).max_by_key(|&i| b[i].len()));
            fit.map(|i| b.swap_remove(i))
        })
        .unwrap_or_default();
    v.resize(len, 0.0);
    v.truncate(len);
    v
}

/// Values the pool of one thread holds at most (32 MB): on sessions of short activities one
/// group table is tens of MB, and eight of them kept by every thread that ever planned were
/// most of a server's memory.
const POOL_VALUES: usize = 4 << 20;

/// Returns a dropped table's buffer to the pool (which keeps up to eight, of at most
/// [`POOL_VALUES`] values together).
pub(super) fn give_back(w: Vec<f64>) {
    BUFFERS.with(|b| {
        let mut b = b.borrow_mut();
        let held: usize = b.iter().map(Vec::capacity).sum();
        if b.len() < 8 && held + w.capacity() <= POOL_VALUES {
            b.push(w);
        }
    });
}

/// Empties this thread's pool, for a long-lived process between jobs (the server's workers).
pub fn release() {
    BUFFERS.with(|b| b.borrow_mut().clear());
}
