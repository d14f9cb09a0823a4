//! Zhang–Suen thinning and the skeleton's branches as ordered pixel chains.

/// Zhang & Suen's two-subiteration thinning of `on` (booleans, rows first) to
/// an 8-connected skeleton one pixel wide.
pub fn zhang_suen(on: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut img = on.to_vec();
    let get = |img: &[bool], x: isize, y: isize| {
        x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h && img[y as usize * w + x as usize]
    };
    loop {
        let mut changed = false;
        for pass in 0..2 {
            let mut del = Vec::new();
            for y in 0..h as isize {
                for x in 0..w as isize {
                    if !img[y as usize * w + x as usize] {
                        continue;
                    }
                    // P2..P9 clockwise from north.
                    let n = [
                        get(&img, x, y - 1),
                        get(&img, x + 1, y - 1),
                        get(&img, x + 1, y),
                        get(&img, x + 1, y + 1),
                        get(&img, x, y + 1),
                        get(&img, x - 1, y + 1),
                        get(&img, x - 1, y),
                        get(&img, x - 1, y - 1),
                    ];
                    let b = n.iter().filter(|&&v| v).count();
                    let a = (0..8).filter(|&k| !n[k] && n[(k + 1) % 8]).count();
                    let (p2, p4, p6, p8) = (n[0], n[2], n[4], n[6]);
                    let cond = if pass == 0 {
                        !(p4 && p6 && (p2 || p8))
                    } else {
                        !(p2 && p8 && (p4 || p6))
                    };
                    if (2..=6).contains(&b) && a == 1 && cond {
                        del.push(y as usize * w + x as usize);
                    }
                }
            }
            changed |= !del.is_empty();
            for p in del {
                img[p] = false;
            }
        }
        if !changed {
            return img;
        }
    }
}

/// The skeleton's neighbours of pixel `p`: 4-neighbours, and diagonal ones
/// only where no 4-neighbour already joins the two (so a staircase is a chain,
/// not a row of triangles).
pub fn neighbours(skel: &[bool], w: usize, h: usize, p: usize) -> Vec<usize> {
    let (x, y) = ((p % w) as isize, (p / w) as isize);
    let on = |dx: isize, dy: isize| {
        let (nx, ny) = (x + dx, y + dy);
        (nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h)
            .then(|| ny as usize * w + nx as usize)
            .filter(|&q| skel[q])
    };
    let mut out: Vec<usize> = [(1, 0), (-1, 0), (0, 1), (0, -1)]
        .iter()
        .filter_map(|&(dx, dy)| on(dx, dy))
        .collect();
    for (dx, dy) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
        if on(dx, 0).is_none() && on(0, dy).is_none() {
            out.extend(on(dx, dy));
        }
    }
    out
}

/// The skeleton cut into chains of pixels between ends and junctions (pixels
/// whose neighbour count is not 2); a closed loop is one chain.
pub fn branches(skel: &[bool], w: usize, h: usize) -> Vec<Vec<usize>> {
    let nb: Vec<Vec<usize>> = (0..w * h)
        .map(|p| {
            if skel[p] {
                neighbours(skel, w, h, p)
            } else {
                Vec::new()
            }
        })
        .collect();
    let is_node = |p: usize| skel[p] && nb[p].len() != 2;
    let mut used = std::collections::HashSet::new();
    let mut out = Vec::new();
    let walk = |start: usize, next: usize, used: &mut std::collections::HashSet<(usize, usize)>| {
        let mut chain = vec![start];
        let (mut prev, mut cur) = (start, next);
        loop {
            used.insert((prev.min(cur), prev.max(cur)));
            chain.push(cur);
            if is_node(cur) || cur == start {
                break;
            }
            let Some(&n) = nb[cur]
                .iter()
                .find(|&&n| n != prev && !used.contains(&(cur.min(n), cur.max(n))))
            else {
                break;
            };
            (prev, cur) = (cur, n);
        }
        chain
    };
    for p in (0..w * h).filter(|&p| is_node(p)) {
        for &n in &nb[p] {
            if !used.contains(&(p.min(n), p.max(n))) {
                out.push(walk(p, n, &mut used));
            }
        }
        if nb[p].is_empty() {
            out.push(vec![p]);
        }
    }
    for p in (0..w * h).filter(|&p| skel[p] && !is_node(p)) {
        for &n in &nb[p] {
            if !used.contains(&(p.min(n), p.max(n))) {
                out.push(walk(p, n, &mut used));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thick_bar_thins_to_one_chain_of_about_its_length() {
        let (w, h) = (30, 9);
        let on: Vec<bool> = (0..w * h)
            .map(|p| (3..6).contains(&(p / w)) && (2..28).contains(&(p % w)))
            .collect();
        let skel = zhang_suen(&on, w, h);
        let n = skel.iter().filter(|&&s| s).count();
        assert!((20..=26).contains(&n), "{n} skeleton pixels");
        let b = branches(&skel, w, h);
        assert_eq!(b.len(), 1, "{b:?}");
        assert_eq!(b[0].len(), n);
    }
}
