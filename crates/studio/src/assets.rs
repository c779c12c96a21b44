//! The page, embedded in the binary (no CDN, no build step): plain HTML, CSS and JavaScript,
//! with the 3-D view written directly on WebGL.

use std::sync::LazyLock;

use fringe_recon::plan::Unwrap;

/// `index.html` as written, its unwrapping menu a placeholder ([`index_html`] fills it).
pub const INDEX_HTML: &str = include_str!("../assets/index.html");
/// Where [`INDEX_HTML`] lists the unwrapping methods.
const UNWRAP_MENU: &str = "<!-- unwrapping methods -->";

/// The page served: [`INDEX_HTML`] with the library's unwrapping methods in its menu (every
/// [`Unwrap`] but Gray code: the studio's scans project no Gray-code frames), so a new method
/// appears without touching the page.
pub fn index_html() -> &'static str {
    static PAGE: LazyLock<String> = LazyLock::new(|| {
        let options: String = Unwrap::ALL
            .iter()
            .filter(|u| **u != Unwrap::Gray)
            .map(|u| {
                let (name, help) = (u.name(), escape(u.help()));
                format!(r#"<option value="{name}" title="{help}">{name}</option>"#)
            })
            .collect();
        INDEX_HTML.replacen(UNWRAP_MENU, &options, 1)
    });
    &PAGE
}

/// `text` safe inside a double-quoted HTML attribute.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('"', "&quot;").replace('<', "&lt;").replace('>', "&gt;")
}
/// `app.js`.
pub const APP_JS: &str = include_str!("../assets/app.js");
/// `style.css`.
pub const STYLE_CSS: &str = include_str!("../assets/style.css");
