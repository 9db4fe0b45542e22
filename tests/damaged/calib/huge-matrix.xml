<?xml version="1.0"?>
<opencv_storage>
<camera_matrix type_id="opencv-matrix"><rows>2000000000</rows><cols>2000000000</cols><dt>d</dt><data>1 2 3</data></camera_matrix>
</opencv_storage>
