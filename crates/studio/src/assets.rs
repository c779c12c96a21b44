//! The page, embedded in the binary (no CDN, no build step): plain HTML, CSS and JavaScript,
//! with the 3-D view written directly on WebGL.

/// `index.html`.
pub const INDEX_HTML: &str = include_str!("../assets/index.html");
/// `app.js`.
pub const APP_JS: &str = include_str!("../assets/app.js");
/// `style.css`.
pub const STYLE_CSS: &str = include_str!("../assets/style.css");
