// Shared by the camera-matching passes: the Gaussian taps and the rectangle of the eye a texel is in.
uniform float u_taps[49];   // normalised weights at offsets -u_radius..u_radius
uniform int u_radius;
uniform int u_wrap_x;       // 1: x wraps inside the eye (an equirect image's longitude)
uniform int u_layout;       // 0 one image, 1 top-bottom eyes (left on top), 2 left-right eyes
uniform ivec2 u_size;       // the layer's size (texels)

// (x, y, w, h) of the eye holding texel p, in texels (GL rows from the bottom).
ivec4 eye_rect(ivec2 p) {
    if (u_layout == 1) {
        int h = u_size.y / 2;
        return p.y >= h ? ivec4(0, h, u_size.x, h) : ivec4(0, 0, u_size.x, h);
    }
    if (u_layout == 2) {
        int w = u_size.x / 2;
        return p.x >= w ? ivec4(w, 0, w, u_size.y) : ivec4(0, 0, w, u_size.y);
    }
    return ivec4(0, 0, u_size);
}

// Which eye texel p shows (0 left).
int eye_of(ivec2 p) {
    if (u_layout == 1) return p.y >= u_size.y / 2 ? 0 : 1;
    if (u_layout == 2) return p.x >= u_size.x / 2 ? 1 : 0;
    return 0;
}
