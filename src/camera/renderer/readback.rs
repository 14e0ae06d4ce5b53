//! Reading rendered frames back: waiting for a frame's submission, copying the read-back
//! region out of its padded rows, and the background outside the region.

use super::*;

impl Renderer {
    /// Waits for a submitted frame and reads it back (frames must be finished in submission
    /// order, and at most two may be pending).
    pub fn finish(&self, pending: PendingFrame) -> Result<Frame, CameraError> {
        self.finish_reusing(pending, None)
    }

    /// As [`Renderer::finish`], writing into the buffers of a frame that is no longer needed
    /// (a dataset recycles them: no page faults for two fresh megabytes a frame).
    pub fn finish_reusing(
        &self,
        pending: PendingFrame,
        reuse: Option<Frame>,
    ) -> Result<Frame, CameraError> {
        let (fw, fh) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        let [rx, ry, w, h] = pending.region;
        let row = padded_row(w, 4);
        let [color_buf, id_buf] = &self.readback[pending.slot];
        let color_bytes = self.read(color_buf, &pending.submission, row, w * 4, h)?;
        let id_bytes = self.read(id_buf, &pending.submission, row, w * 4, h)?;
        let (rx, ry, w, h) = (rx as usize, ry as usize, w as usize, h as usize);
        let (mut rgb, mut ids) = reuse.map(|f| (f.rgb, f.ids)).unwrap_or_default();
        fill_repeating(&mut rgb, &pending.background, fw * fh);
        ids.clear();
        ids.resize(fw * fh, 0);
        for y in 0..h {
            let dst = (ry + y) * fw + rx;
            let src = &color_bytes[y * w * 4..(y + 1) * w * 4];
            for (x, p) in src.chunks_exact(4).enumerate() {
                rgb[(dst + x) * 3..(dst + x) * 3 + 3].copy_from_slice(&p[..3]);
            }
            for (x, b) in id_bytes[y * w * 4..(y + 1) * w * 4]
                .chunks_exact(4)
                .enumerate()
            {
                ids[dst + x] = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
        }
        Ok(Frame {
            width: fw as u32,
            height: fh as u32,
            rgb,
            ids,
        })
    }

    fn read(
        &self,
        buf: &wgpu::Buffer,
        submission: &wgpu::SubmissionIndex,
        padded: u32,
        row_bytes: u32,
        rows: u32,
    ) -> Result<Vec<u8>, CameraError> {
        let slice = buf.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        // Wait for this frame's submission only: the next one may still be rendering.
        self.ctx
            .device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(submission.clone()),
                timeout: None,
            })
            .map_err(|e| CameraError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| CameraError::Readback(e.to_string()))?
            .map_err(|e| CameraError::Readback(e.to_string()))?;
        let mut out = Vec::with_capacity((row_bytes * rows) as usize);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| CameraError::Readback(e.to_string()))?;
            for r in 0..rows as usize {
                let start = r * padded as usize;
                out.extend_from_slice(&data[start..start + row_bytes as usize]);
            }
        }
        buf.unmap();
        Ok(out)
    }
}

/// Sets `buf` to `count` copies of `pattern`, doubling the filled prefix (memcpy speed).
fn fill_repeating(buf: &mut Vec<u8>, pattern: &[u8], count: usize) {
    let len = pattern.len() * count;
    buf.clear();
    buf.resize(len, 0);
    if len == 0 {
        return;
    }
    buf[..pattern.len()].copy_from_slice(pattern);
    let mut filled = pattern.len();
    while filled < len {
        let n = filled.min(len - filled);
        buf.copy_within(..n, filled);
        filled += n;
    }
}

/// The region to read back (the whole frame when none), once the request is known to be
/// drawable: the region inside the `size` image, at most `max_objects` objects, each naming
/// one of the `meshes` uploaded.
pub(super) fn checked(
    region: Option<[u32; 4]>,
    (fw, fh): (u32, u32),
    objects: &[super::RenderObject],
    meshes: usize,
    max_objects: usize,
) -> Result<[u32; 4], super::CameraError> {
    use super::CameraError::Invalid;
    let region = match region {
        Some([x, y, w, h]) if w > 0 && h > 0 && x + w <= fw && y + h <= fh => [x, y, w, h],
        Some(r) => {
            return Err(Invalid(format!(
                "read-back region {r:?} is empty or outside the {fw}x{fh} image"
            )));
        }
        None => [0, 0, fw, fh],
    };
    if objects.len() > max_objects {
        return Err(Invalid(format!(
            "{} objects: at most {max_objects} per frame",
            objects.len()
        )));
    }
    if let Some((k, o)) = objects.iter().enumerate().find(|(_, o)| o.mesh >= meshes) {
        return Err(Invalid(format!(
            "object {k} names mesh {} of {meshes}",
            o.mesh
        )));
    }
    Ok(region)
}

#[cfg(test)]
mod tests {
    #[test]
    fn fill_repeating_writes_whole_copies() {
        let mut buf = vec![9u8; 4];
        super::fill_repeating(&mut buf, &[1, 2, 3], 5);
        assert_eq!(buf, [1, 2, 3].repeat(5));
        super::fill_repeating(&mut buf, &[7, 8, 9], 0);
        assert!(buf.is_empty());
        super::fill_repeating(&mut buf, &[4, 5, 6], 1);
        assert_eq!(buf, [4, 5, 6]);
    }
}
