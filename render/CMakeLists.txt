# Plots from plain series to PNG, off-screen through OSMesa; knows nothing of the engine.
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
pkg_check_modules(FREETYPE REQUIRED IMPORTED_TARGET freetype2)
pkg_check_modules(LIBPNG REQUIRED IMPORTED_TARGET libpng)

add_library(render STATIC
  canvas.cpp gl_context.cpp layout.cpp overlay.cpp plot.cpp png.cpp renderer.cpp text.cpp)
target_include_directories(render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(render PRIVATE PkgConfig::OSMESA PkgConfig::FREETYPE PUBLIC PkgConfig::LIBPNG)
