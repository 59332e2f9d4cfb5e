<?xml version="1.0"?>
<package format="2">
  <name>anno_drake</name>
  <version>0.1.0</version>
  <description>Models of the PROBOT Anno arm and the course's lab scenes for anno-drake.</description>
  <maintainer email="anno-drake@example.com">anno-drake developers</maintainer>
  <license>MIT</license>
</package>
