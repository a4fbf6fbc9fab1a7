//! Brick part images (`render --brick i/N -o part_i.exr`) and their
//! compositing (`precast composite`): an OpenEXR file per part with the
//! channels of `picture::save_exr` (premultiplied intensity as R = G = B,
//! or a colour render's own R, G, B; A = 1 - T, Z) plus `entry`, where
//! along each ray the part's samples begin, and a `precast.part` text
//! attribute `i/N WxH ID` (`i/N WxH ID colour` for a colour render) naming
//! the part and the render it belongs to (ID: a hash of the scene, camera
//! and options), so parts of different renders are refused. Colour parts
//! composite channel by channel: the components share sigma, so one
//! transmittance and entry serve all three.

use std::path::{Path, PathBuf};

use exr::prelude::{
    read_first_flat_layer_from_file, AttributeValue, FlatSamples, Image, SpecificChannels, Text,
    WritableImage,
};

use clap::ValueEnum;

use crate::blend::{combine, Blend, Projection};
use crate::brick::composite_planes;
use crate::error::Error;
use crate::picture::FloatImage;
use crate::stats::Rendered;

const ATTRIBUTE: &str = "precast.part";

/// One part as read back.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    pub path: PathBuf,
    pub index: u32,
    pub count: u32,
    pub width: u32,
    pub height: u32,
    pub id: String,
    /// What the render's rays did with their samples: a projection's parts
    /// compose by `blend::combine` (a MIP by the largest value), not by
    /// compositing.
    pub blend: Blend,
    /// Intensity (0..255) per pixel: one plane, or a colour render's red,
    /// green and blue; then transmittance and entry per pixel.
    pub intensity: Vec<Vec<f32>>,
    pub transmittance: Vec<f32>,
    pub entry: Vec<f32>,
}

fn bad(path: &Path, msg: String) -> Error {
    Error::Image {
        path: path.to_path_buf(),
        msg,
    }
}

/// The identity of a bricked render: a hash of its volume, camera,
/// transfer function and options (the part itself excluded).
pub fn render_id(
    scene: &crate::scene::Scene,
    camera: &crate::camera::Camera,
    opts: &crate::params::RenderOptions,
) -> Result<String, crate::volume::VolumeError> {
    use crate::experiment::fnv1a;
    let whole = crate::params::RenderOptions {
        brick: None,
        ..opts.clone()
    };
    let mut h = scene.volume.content_hash(0xcbf2_9ce4_8422_2325, fnv1a)?;
    h = fnv1a(
        format!("{camera:?} {:?} {whole:?}", scene.transfer).as_bytes(),
        h,
    );
    Ok(format!("{h:016x}"))
}

/// Writes part `index` of `count` of the render `id`.
pub fn save(path: &Path, r: &Rendered, index: u32, count: u32, id: &str) -> Result<(), Error> {
    let (w, h) = (r.image.width as usize, r.image.height as usize);
    let planes = crate::picture::ExrPlanes::new(
        path,
        &r.image,
        r.colour.as_deref(),
        &r.transmittance,
        &r.depth,
    )?;
    if (r.entry.width, r.entry.height) != (r.image.width, r.image.height) {
        return Err(bad(path, "the EXR planes differ in size".into()));
    }
    let channels = SpecificChannels::build()
        .with_channel("R")
        .with_channel("G")
        .with_channel("B")
        .with_channel("A")
        .with_channel("Z")
        .with_channel("entry")
        .with_pixel_fn(|p: exr::math::Vec2<usize>| {
            let i = p.1 * w + p.0;
            let (red, green, blue, alpha, z) = planes.pixel(i);
            (red, green, blue, alpha, z, r.entry.data[i])
        });
    let mut image = Image::from_channels((w, h), channels);
    image.layer_data.attributes.other.insert(
        Text::from(ATTRIBUTE),
        AttributeValue::Text(Text::from(
            format!(
                "{index}/{count} {w}x{h} {id}{}{}",
                if r.colour.is_some() { " colour" } else { "" },
                if r.stats.blend.is_empty() || r.stats.blend == "composite" {
                    String::new()
                } else {
                    format!(" blend={}", r.stats.blend)
                }
            )
            .as_str(),
        )),
    );
    image
        .write()
        .to_file(path)
        .map_err(|e| bad(path, e.to_string()))
}

/// Reads a part written by [`save`].
pub fn load(path: &Path) -> Result<Part, Error> {
    let image = read_first_flat_layer_from_file(path).map_err(|e| match e {
        exr::error::Error::Io(io) => Error::Io {
            path: path.to_path_buf(),
            cause: io,
        },
        other => bad(path, format!("not a readable OpenEXR file: {other}")),
    })?;
    let key = Text::from(ATTRIBUTE);
    let found = image
        .layer_data
        .attributes
        .other
        .get(&key)
        .or_else(|| image.attributes.other.get(&key));
    let label = match found {
        Some(AttributeValue::Text(t)) => t.to_string(),
        _ => {
            return Err(bad(
                path,
                format!("no {ATTRIBUTE} attribute: not a part written by `render --brick`"),
            ))
        }
    };
    let parsed = (|| {
        let mut words = label.split_whitespace();
        let (i, n) = words.next()?.split_once('/')?;
        let (w, h) = words.next()?.split_once('x')?;
        let id = words.next()?.to_string();
        let rest: Vec<&str> = words.collect();
        let (colour, rest) = match rest.split_first() {
            Some((&"colour", tail)) => (true, tail),
            _ => (false, &rest[..]),
        };
        let blend = match rest {
            [] => Blend::Composite,
            [b] => Blend::from_str(b.strip_prefix("blend=")?, false)
                .ok()
                .filter(|b| b.projects())?,
            _ => return None,
        };
        Some((
            i.parse().ok()?,
            n.parse().ok()?,
            w.parse().ok()?,
            h.parse().ok()?,
            id,
            colour,
            blend,
        ))
    })();
    let Some((index, count, width, height, id, colour, blend)) = parsed else {
        return Err(bad(
            path,
            format!("malformed {ATTRIBUTE} attribute '{label}'"),
        ));
    };
    let size = image.layer_data.size;
    if (size.0, size.1) != (width as usize, height as usize) {
        return Err(bad(
            path,
            format!(
                "the image is {}x{} but its part says {width}x{height}",
                size.0, size.1
            ),
        ));
    }
    let plane = |name: &str| -> Result<Vec<f32>, Error> {
        let c = image
            .layer_data
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .ok_or_else(|| bad(path, format!("no '{name}' channel")))?;
        match &c.sample_data {
            FlatSamples::F32(v) => Ok(v.clone()),
            _ => Err(bad(path, format!("channel '{name}' is not 32-bit float"))),
        }
    };
    let names: &[&str] = if colour { &["R", "G", "B"] } else { &["R"] };
    let intensity = names
        .iter()
        .map(|n| Ok(plane(n)?.into_iter().map(|v| v * 255.0).collect()))
        .collect::<Result<Vec<Vec<f32>>, Error>>()?;
    let transmittance = plane("A")?.into_iter().map(|a| 1.0 - a).collect();
    Ok(Part {
        path: path.to_path_buf(),
        index,
        count,
        width,
        height,
        id,
        blend,
        intensity,
        transmittance,
        entry: plane("entry")?,
    })
}

/// Composites the parts of one render (all of them, each once) front to
/// back per pixel: the intensity image (a colour render's red, green and
/// blue) and the transmittance.
pub fn composite_parts(parts: &[Part]) -> Result<(Vec<FloatImage>, FloatImage), Error> {
    let Some(first) = parts.first() else {
        return Err(Error::Image {
            path: PathBuf::new(),
            msg: "no parts to composite".into(),
        });
    };
    for p in parts {
        if (p.count, p.width, p.height, &p.id, p.intensity.len())
            != (
                first.count,
                first.width,
                first.height,
                &first.id,
                first.intensity.len(),
            )
        {
            return Err(bad(
                &p.path,
                format!(
                    "part {}/{} {}x{} of render {} does not belong with {} (part {}/{} {}x{} of render {})",
                    p.index,
                    p.count,
                    p.width,
                    p.height,
                    p.id,
                    first.path.display(),
                    first.index,
                    first.count,
                    first.width,
                    first.height,
                    first.id
                ),
            ));
        }
    }
    if let Some(p) = parts.iter().find(|p| p.index >= p.count) {
        return Err(bad(
            &p.path,
            format!("part {}/{} is out of range", p.index, p.count),
        ));
    }
    for i in 0..first.count {
        let n = parts.iter().filter(|p| p.index == i).count();
        if n != 1 {
            return Err(bad(
                &first.path,
                format!(
                    "part {i} of {} is given {n} times (each part exactly once)",
                    first.count
                ),
            ));
        }
    }
    if parts.len() != first.count as usize {
        return Err(bad(
            &first.path,
            format!(
                "{} parts given for a render of {}",
                parts.len(),
                first.count
            ),
        ));
    }
    let plane = |data: Vec<f64>| FloatImage {
        width: first.width,
        height: first.height,
        data: data.into_iter().map(|v| v as f32).collect(),
    };
    let mut images = Vec::new();
    let mut trans = Vec::new();
    if first.blend.projects() {
        let (image, t) = project_parts(parts, first.blend);
        return Ok((vec![plane(image)], plane(t)));
    }
    for c in 0..first.intensity.len() {
        let planes: Vec<[&[f32]; 3]> = parts
            .iter()
            .map(|p| [&p.intensity[c][..], &p.transmittance[..], &p.entry[..]])
            .collect();
        let (image, t) = composite_planes(&planes);
        images.push(plane(image));
        trans = t;
    }
    Ok((images, plane(trans)))
}

/// A projection's parts combined per pixel, front to back by entry
/// (`blend::combine`): the projected gray level and the transmittance (0
/// where any part took a sample).
fn project_parts(parts: &[Part], blend: Blend) -> (Vec<f64>, Vec<f64>) {
    let n = parts.first().map_or(0, |p| p.transmittance.len());
    let mut order: Vec<&Part> = Vec::with_capacity(parts.len());
    let (mut image, mut trans) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        order.clear();
        order.extend(parts);
        order.sort_by(|a, b| a.entry[i].total_cmp(&b.entry[i]));
        let p = order.iter().fold(Projection::default(), |acc, part| {
            let this = Projection {
                value: f64::from(part.intensity[0][i]),
                hit: part.transmittance[i] < 1.0,
                at: 0.0,
            };
            combine(acc, this, blend)
        });
        image.push(if p.hit { p.value } else { 0.0 });
        trans.push(if p.hit { 0.0 } else { 1.0 });
    }
    (image, trans)
}
