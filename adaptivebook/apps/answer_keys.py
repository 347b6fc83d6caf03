"""Fingerprints of the answers of notebook 09 (teacher/answer_keys.py wrote them).

Salted digests only: the cells within each numeric answer's tolerance, the values of
each expression at fixed sample points, the digest of a True/False answer. The
answers themselves are not in the package.
"""

# ruff: noqa: E501
KEYS = {
    'W1': {
        'tag': 'W1',
        'values': ('3d8cadd56043f38e', '4d77374d024ca95b', '185f0290a4dfe3cc'),
        'partials': {
            'x1': ('5e9fe79597de6683', 'c7d28ccf30694b61', '5084d09021e41a83'),
            'x2': ('c766383286d8a6b9', '251c7c5eefa5aedc', '42b255b80df112cd'),
            'theta_hat1': ('521980565f745271', 'ecfdbe4316920fa6', '6f6c581aa24a691c'),
            'k1': ('a3a7878a7866a6ee', '8097331d598e4ba6', '6211bfa732d6c3f3'),
            'k2': ('a2022ad3ea54f0b4', '9e0c6463b96115ae', 'e7b8335b9e2028f2'),
            'lam': ('28a4a29a68a57e8b', '9be12b1ef0f6197e', '9a904ca1b88dbb15'),
            'delta': ('473d81e19bda71bd', '8bb0616f04d1669e', 'b0a705a82b1d7bd7'),
            'eps_psi': ('992daf15afc301ed', '357f3524032dc38e', '0c1f3d169470594c'),
        },
        'negative': ('50800ea8f1ad9fda', '2adce623b482a92a', '8ea73d8905fd0a9f'),
        'deps': frozenset({'ffd072e939879c52'}),
    },
    'zeta1': {
        'tag': 'zeta1',
        'values': ('72370bbace75c33e', 'c77e3f5231da4e96', '1968fba22fe04067'),
        'partials': {
            'x1': ('c1ff89e955a1760c', '046c6ccbf5e0ca6a', 'a4ca3a1932523af5'),
            'x2': ('b66a71d9b6d62929', 'd94ec83b56ccc41d', 'f625f5b7bba382e5'),
            'theta_hat1': ('fba29d6487f57e5e', '6a1bee91662ffff2', 'ceac6f2e2c0c5e34'),
            'k1': ('73fe8586c6e6b2c4', '80d0ac9348ef74a8', '740fd1aeaf266735'),
            'k2': ('4e113ebc5a4a0f23', 'f3ffe324da1eeeb4', '4bd22dc43d2dd634'),
            'lam': ('7af7a4d948b722ab', '4b12eaa11a215cd9', '308f0f92f0a5120e'),
            'delta': ('7c27533b97e62fa8', '2bf79df183735057', '397a8e2cf80c4bf2'),
            'eps_psi': ('629ec56037bbd23c', '8975fb9a9f9ce0f6', '82756276d58f0a96'),
        },
        'negative': ('e06adb53fcc3fac0', '6f3c3c274923a18b', '022575b9f4741ef1'),
        'deps': frozenset({'3fcf7e4042552f4b', 'a444b6453b3da172', 'e1ec70c589221381', 'fda3eea6fffafc0a'}),
    },
    'alpha1': {
        'tag': 'alpha1',
        'values': ('f9127aaa3e2c7705', '360574677c527111', '71ae8d0c69f72af8'),
        'partials': {
            'x1': ('b662054ff6a38ef0', '8693fef03f691d8d', 'd8014276d0714357'),
            'x2': ('d10fa96e4a3705fd', 'a15b33ab96f630dd', 'fa2ad346f660ff21'),
            'theta_hat1': ('bd8f54beb545767b', '574a6a3e7a461fdb', 'bb04ad95bf42cfd1'),
            'k1': ('8e0e5c27caaf067e', 'b5b3435bb5b37e0b', '11066a3827893718'),
            'k2': ('b898c11992fd0f1d', '33f3c06a58909470', '93f637e5988e3ca5'),
            'lam': ('61fd94da67a3fd3b', 'af0bb45579d1fe9d', 'b8b3c9f6c4c01162'),
            'delta': ('ea909b79f999d710', 'e1d34229bb6e5978', 'd120993e68e20057'),
            'eps_psi': ('ada9332155a5034e', 'a7f4e0e8e734d12d', '425fd7600e9fa369'),
        },
        'negative': ('35c4f639ae13b50e', '110da18e8ee84841', 'bdb683e1f553f2c2'),
        'deps': frozenset({'1151281a6f71df18', '5220bfa0c750b057', '5698e9f072a434de', '9771e09d92bf7716', 'a78b81e45717f5b0', 'f4c75a03705c2e1a'}),
    },
    'w2': {
        'tag': 'w2',
        'values': ('85b97c99cf3fb02a', '33ad513d54d404d1', '17061d79deb5ba55'),
        'partials': {
            'x1': ('a22c611dcc43ca41', '8a462310c16d4f2f', 'ab5079b63b7fefcf'),
            'x2': ('2cbd12b13d51eae5', '6f7444b6419832cd', 'da3611fc41b49fcd'),
            'theta_hat1': ('7694048902c1f45e', '11569ae148166f7d', '9f36eb8ccd0ab0d5'),
            'k1': ('6fc6afc821bc165a', '2e35206b864cfb49', '4ed583e4f59e07f4'),
            'k2': ('0d1867fed585e8c2', '8567c44ca11cb586', '9033e452c230bb4a'),
            'lam': ('adc62f47d8b89a1f', 'd8c7bf4dacbdf0a1', 'fd1edb6f032a9d81'),
            'delta': ('7eb3481fb2b009c8', '57fd94924a16ed06', 'e786f6f763f4e8aa'),
            'eps_psi': ('a94b710586cd665a', 'fe3a0ee1ad10acfa', 'f638ca8f4fbd98d3'),
        },
        'negative': ('19867fad8a82503e', '0839ed5463c446bc', 'd4b6ba27b4461002'),
        'deps': frozenset({'0b35e4950822c6f9', '3d613cb138a29849', '3fe338a757008f03', '49b5fb0ff9eb83af', '4b142f6e607bfbf3', 'bd05df0517f2cb7c'}),
    },
    't_escape': {
        'tag': 't_escape',
        'rel': {
            'w': 0.00012499218815098065,
            'cells': frozenset({'32ea4504b25ab290', '3a2dfac7a1e147bd', '3b3520cabb98069b', '3b84496b06742b6d', '4ee6fc40efe7a1f7', '5e6ae5607506dc17', '72d6090328624a9a', '85e543d736bff819', '89269aed731588f8', 'b399e5f5cf48f760', 'be6c2b05f508b1ab', 'e3fe876ce29955ec', 'f6130db83be1c5e0', 'f87178e80b98ddcb', 'fe8153ac31da7b37'}),
        },
        'abs': None,
        'digits': '17820ebff3d86682',
        'sign': '81dacf477dc2b25c',
        'inverse': {
            'w': 0.002496880198587199,
            'cells': frozenset({'36a1810dd20e43ce', '5d670bf7836b6528', '6b7505e086d62fa4', '6f18e124a6a9a413', '776fd02fc6e2de9f', '81c38343bc269547', '8255ab527384bed5', '8550321deda9b88c', '9188383b51bbaec5', 'a0c993565848b104', 'b124bd0590b74bfe', 'b8bfb1beacca6ce0', 'c6d40c7bb26b86c5', 'c8de112ff511a478', 'd6322fa152195969'}),
        },
        'n_digits': 2,
        'near': {
            'w': 0.28782313662425574,
            'cells': frozenset({'252c2b361288ee8d', '28e8f128ffbf13df', '2beffe928fd07fcd', '302151f919e8e958', '37384c5d51c61dc9', '6bceea65b5513e33', '7ed8d8af8da6b430', '811433157dbb54d2', '94323cf591f0eb51', '9699f335044c72ad', 'af21a959e5c2e2c8', 'b2f06637795f3c2c', 'cd24e947881520e4', 'cf5b5d9cf624c735', 'd2509cde4acc350f', 'e65da4456d7dd089', 'f8a080345e19c7a9'}),
        },
    },
    'growth': {
        'tag': 'growth',
        'rel': {
            'w': 0.006230549750636074,
            'cells': frozenset({'13d344f667c0b5f0', '2613ab377d73bfc9', '2e751de33265a0b6', '38ceef35ed5d709d', '3a6526e90d2466ab', '40bf4bbb0e148656', '9a9f320ab9816136', '9f347b6c04f6ce8e', 'b4368e69938e34f0', 'c15279e870d81b09', 'cf522dba1745a4f8', 'da17f2fe7801c8ca', 'eda15d1d89ca17c8', 'f073a86c113e9a61', 'f296d17ff2f87675'}),
        },
        'abs': None,
        'digits': '9f47539f569c7932',
        'sign': 'd83884551165f3f4',
        'inverse': {
            'w': 0.012422519998557154,
            'cells': frozenset({'01f7579711e3bb58', '41b94e6a3007ba0c', '57a0ee9845a7a8c4', '6637fcbfdd1a0ddb', '7a4481f36c74c6ef', '87ced68d16477567', '9447f781b850caaf', 'a714f19751d0ecd7', 'ae6f3425a53c346b', 'c21ff74bfff0bbfc', 'cf8d01f4ab45ba76', 'dd02e7d28b0d2e0c', 'e5457c74e0c17a3e', 'e766f1c1ee3543f8', 'eac5d239226de62a'}),
        },
        'n_digits': 2,
        'near': {
            'w': 0.28782313662425574,
            'cells': frozenset({'10a4075daba15c71', '18f4c4800dec389a', '2c4d29d5c782f91a', '43c136a19e23a15f', '4aef27278d282a9c', '5db70e53998d2168', '5ef495f216e02ba5', '6256423102ae684d', '7601a0934e6496b9', '7b638fc9ad19ccdc', '8040a58c7f958dd1', '97b3620211d22119', 'a2d4a5db1fd58f67', 'bc79f2c9584c49b9', 'cdf74e6e9ce022d9', 'e4f32cf3eebfe516', 'f5fd5f6957fc8454'}),
        },
    },
    'ratios': {
        1: {
            'tag': 'ratios/1',
            'rel': {
                'w': 1.2499921875651036e-05,
                'cells': frozenset({'2e7c567bad0dd95b', '406eaf5810b674f9', '5ba6f689cc2e503e', '6a94ca2fb103f33e', '9c87c9c03a0fcc9d', '9e9cb9090629309c', 'ac29399f9cf06578', 'bc106c53388291da', 'c9014a6173cc02b3', 'c97d16f2b8cff926', 'dfe00dc1764df409', 'e0267861fa26aad5', 'f079be2914f103ab', 'ff18d092343f4c45', 'ffbdf60a53b00b71'}),
            },
            'abs': None,
            'digits': 'd0985d7b89c5a100',
            'sign': '5b6e46f8c348ee94',
            'inverse': None,
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0cb8e98dd6a98fd3', '182c131b090da5c3', '1f93d3333482c782', '221be687000033a3', '29fc590eb7e8c674', '37c58da10f05375b', '507e3ba0a893f830', '56c9b8915b7ad7ff', '5a7e79f995e09db3', '6c5ec255876bc322', 'b45e62600ce3d013', 'c3cdf6190e2b8618', 'cb3d6affec56fa8f', 'd07e7b6759e7b025', 'e9a866621910a50e', 'f1e888394fcc1b97', 'f9a594340ecef429'}),
            },
        },
        2: {
            'tag': 'ratios/2',
            'rel': {
                'w': 1.2499921875651036e-05,
                'cells': frozenset({'11daf04cbe8715ac', '1ba4ba65374d3fac', '21084a324fa5c512', '683d5d233babd356', '6dd6e2bde440a93c', '721a1ae47ae49132', '790342146b13bb7a', '9fa2bcf57df2d272', 'a173b6bf9d0f65ee', 'a770f4c4cff9c648', 'b951ceb77ff422c6', 'bef4b170b543f4b2', 'ce91e1fd86669987', 'd2d8f8207192c0c0', 'f556c7f0e67b75bb'}),
            },
            'abs': None,
            'digits': 'd379c3847edd9ea9',
            'sign': '0254ac5a648c5630',
            'inverse': None,
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'05805ae79bc74916', '1b0eb8e3f3a7ef75', '1f592f1cae28af80', '3557418e0733bc92', '6605a0c951b6ce2f', '7b82bac9779df645', '7e033a08f8d1ef76', '830a8da3fb4de27c', '92f5bfcde839017d', 'a60d86afb20de8e8', 'a987e81c81b4a028', 'b4bc29845be8e69a', 'd9a460f04b7b239f', 'dd401d3456fcf875', 'dde4a319a895bb6c', 'ead832bdba3edf73', 'fdbb84f285c127be'}),
            },
        },
        3: {
            'tag': 'ratios/3',
            'rel': {
                'w': 1.2499921875651036e-05,
                'cells': frozenset({'0d2972414a016eda', '18325560ccc89b33', '27f0f4bea3fa936b', '3ab1d0aefa7d2347', '49035cb2ad172a14', '52e4f605201e82ac', '5f774cf6255c1018', '691c9ee8c6ab8463', '713e97d53d7f3d08', '9aedf3bd6df6bd9a', 'a3985f0793bcd26f', 'ba9b23e960fda0e9', 'da716e508b2690e5', 'db4372c17b6ea18c', 'f9dc5442bb34a37d'}),
            },
            'abs': None,
            'digits': '019d21b97ecc3001',
            'sign': '51ff68ca938dbe66',
            'inverse': None,
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'03ee42acb4021c1d', '0a35a4d1568178a8', '1b61d9f42c0c11b4', '2da63263e99d4909', '570e85d94422be8c', '57dcda362013ffe8', '5d4001ebca6928c0', '61552c4466c1861e', '7dbd92019c935524', '846710cd3afc4e9e', '877b7c98291de9b6', '8d250737a54519e7', '8fd587d5201bee0f', '9d6395badc2548d9', 'a0904e3f16c4670a', 'd0c42a73c1aee662', 'f35e2c8131ceaeb3'}),
            },
        },
        4: {
            'tag': 'ratios/4',
            'rel': {
                'w': 1.2499921875651036e-05,
                'cells': frozenset({'0d2bc4ea016c1d28', '218e28239cd24034', '3404fa618b29ea06', '40235abdd14f362d', '4d74a3d2adf8ce79', '59bd2c7836233114', '5e1fe098099b1da8', '6ddfb44939784923', '702fad4fedc5e172', '7d777b9a578e2cc8', 'a83411afb2517a18', 'bf539ae548ae912e', 'd0bb69aee72e1620', 'dbb57ac51534a596', 'edf674255e23ef50'}),
            },
            'abs': None,
            'digits': '4b1dfb54be48be0f',
            'sign': 'c23f9c8352360a02',
            'inverse': None,
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0011a8d40e81f900', '08f51fef86ea4a32', '17c5495a3109ee39', '2ac6fe621d1ca861', '4b61986a652a0d83', '56fe96f7847137ac', '60dfd445826f0503', '66a749a25b460e62', '7b857ca943fe6bdd', 'a613d64cefa10b47', 'a839529e96f0ad2b', 'a9349667dbd6a736', 'ae03dc4a194e648e', 'bac0fe8a3a36c55d', 'c0a4b986b4bce662', 'c6005270ec1e6b0e', 'd38544b7b21f61d1'}),
            },
        },
        5: {
            'tag': 'ratios/5',
            'rel': {
                'w': 1.2499921875651036e-05,
                'cells': frozenset({'04a289eec2946a0e', '09792d5fa75fbf45', '1792eba6f3e2b394', '1805cc6866221bed', '378266906c54484c', '43ce384a76f2b9ae', '4dfc82b108785e1d', '7426f4e65f2b0959', '778716514fa3be29', '8c412cbae410323e', 'a4a35d3622788aab', 'ac69caa8e4732410', 'ac7e2d01bd5354ae', 'd17fdb744d648440', 'e2163f892f80710c'}),
            },
            'abs': None,
            'digits': 'f2986d8c593ad90b',
            'sign': '4aedf0224184a9fe',
            'inverse': None,
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'12c8156f518926e4', '2b53ddbd0a58f5d4', '2f7c14cfd863d0d7', '33922a0226cb100b', '4ec07f617273211b', '4ee0da953acead14', '527dd8dacfeed3c1', '54cc1d2c08d82f43', '5d643209f2a079c9', '626d01bc1a3d3740', '7590994bcf1233d3', '78a2beebea016f46', '9fc78bfd105d1148', 'a7d4554706d34ff1', 'c270d650f9385fce', 'd2f451b6de760292', 'd9ce6ec9bb5d451a'}),
            },
        },
        6: {
            'tag': 'ratios/6',
            'rel': {
                'w': 1.2499921875651036e-05,
                'cells': frozenset({'199897f4e88cdb42', '38f12c7bc47452e9', '3abf6e887bd64d79', '3fc700e4d840a4bf', '4704eeea9a3f0649', '53da3d3cff8947a5', '696f3206c58d9339', '75727414ffd3c807', '8dd31e72d089d096', '9610d089d7f73e00', 'a122b14aea8ebe18', 'a1b83533b4ee667a', 'a4608e1191d0e835', 'aacb4c741a304940', 'dd454bfd1a1eb573'}),
            },
            'abs': None,
            'digits': 'ecbf3c4799f4773d',
            'sign': 'ee103b99ad7f3c0f',
            'inverse': None,
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0ba9ce9439f10938', '0bbae3e722ce433b', '1bd47042723fdd0c', '2f45741361ddf7ad', '3ccaf1e085bc70f9', '644ed29cba856528', '69ca883211a6eee0', '6b3db9d77c6f5e21', '718c898b10195588', '9c4294d52ff59a89', 'b74257c5a99712da', 'bba66e803527c2eb', 'bda52312ea810cb8', 'c03666b0d59af8cb', 'ce25e98c23211a2c', 'd34b02a5b519ddf8', 'e6dbee294414610e'}),
            },
        },
    },
    'ratios_se': {
        1: {
            'tag': 'ratios_se/1',
            'rel': {
                'w': 0.00012499218815098065,
                'cells': frozenset({'152fb70bfd9beaa1', '218bd9fa55ad21cd', '300fda9f3da78c7f', '3818345d2b3530a2', '3d3b2fee5e2f9ba6', '431604814510c4a1', '480752852284c42a', '64226049cb638541', '84df627100a11d5a', '98c6672c4127b92c', '99a1fb603a2c72ac', 'a2bed1051aec64a4', 'a576e038c8f8b66d', 'a80bc154c9c105d5', 'd3bf75725954f532'}),
            },
            'abs': None,
            'digits': 'adac24ab3a1188e9',
            'sign': 'aea94b7568ca72d5',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'054b8da3855d0b7a', '1d789639b0be8e0b', '26c3fb9aa76f013d', '365b9f62530781aa', '3b7880ad7170814b', '5369422846ea29fc', '6105527322d9b550', '76027d269c453743', '81b50a97c8bac12c', 'af738ae32160cd44', 'bc2a7fe1face03ca', 'bedd11e3eb91975f', 'e9770b3d7ded92b8', 'ecc584c45324da66', 'f4374861bafd21bb'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0908ad8421677e32', '1472043cbff19696', '36c4dc401169e89d', '471f10c16d73fe6d', '561fd6e33b4e933e', '74f1c0644c0cc5d6', '8608923962991bc1', '99c4f99e0601a9ff', 'a7a36c6bb3ac16c3', 'ae8966ca07aaf14f', 'b11474edeee33a03', 'dbde5375b19271ae', 'e3e30b8bbc9d44c0', 'e64a24dbfb8f4cd1', 'e8277feae06a22e6', 'fde5d2ea74626aa1', 'ff46b17b31ed1845'}),
            },
        },
        2: {
            'tag': 'ratios_se/2',
            'rel': {
                'w': 0.00012499218815098065,
                'cells': frozenset({'24a9e5b1df14c25c', '28a20d6ab6d0ae77', '39b07d67c4c8ea55', '3a982147d03dbece', '508b3b9d7a9b19c2', '6f4bb7ae0cc455e7', '7127d65038880b4e', '7ce0c5381b023e46', '8449ee0adaffd255', 'bd829fe5aa76cb43', 'bf17b54049b2d50d', 'd17ce2c6691265bc', 'e8a7121b0018508e', 'f441fc51f109a1df', 'f625eb0d117bf09a'}),
            },
            'abs': None,
            'digits': '8487c091d915bbf6',
            'sign': '89dc14a9858875f6',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'3844729f8113e2d2', '41e54afc71cdd589', '435bc9e6c32f9d26', '58e7350d2895d42a', '90c4ea5cf596064a', '92c1447540f89818', '9b6991505be614a0', 'a9cf3715c73df7cb', 'affd1973084d4403', 'daf456103fc27ad5', 'e19b0a73aaeff692', 'e885640c36a32384', 'f23febfd3f97c0dd', 'f55fac8db038d6d7', 'f60e9b3d3119b39b'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0ed0e0e0379035cc', '269baeadd13d41b5', '3d206e04d593f192', '54506a5e240832db', '5af4dcfbf97427de', '61017482fd75a1f9', '631507ea4b758397', '6bab9c011fde85dd', '77f844ee20ceb074', '7d51b11ef6a66d55', '87895558be2c988f', '94c328434c5c8f38', '9da6eb1011812d60', 'a4b1bace1ff498ee', 'a815c546b2270321', 'd4ef01517e400235', 'd98929b60dfcb129'}),
            },
        },
        3: {
            'tag': 'ratios_se/3',
            'rel': {
                'w': 0.00012499218815098065,
                'cells': frozenset({'1144d0219445ed13', '389e106cf0065118', '3d2a5dbe8f3ae880', '3e16ad68f5c26291', '49dada0ffc0616d0', '4d5e9adbda3435c5', '556face7ceeb9938', '5ea368f534c11d3f', '6943a7ed0c92986a', '970248fd82be1d9b', 'a34a156cec139986', 'a9b4e7618030ad65', 'b5e674535357adf6', 'f7f8cb922aadc44b', 'f803e848522c52a2'}),
            },
            'abs': None,
            'digits': 'f7884828dd2f2a04',
            'sign': '6d11c6e55b0d031e',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'0b4e192a7cee097f', '2827f53d7c4ef5c2', '2b79082d445db7c0', '395a9510f5503baf', '4b1a21019bfa64c6', '89bbfd64b9746275', '92e9eb337f7754fa', '958d65e58e42741c', '95fdc175d14c057b', '9853138baead6dde', '9d542e8bf8ec8269', 'ad9e832e9a315408', 'b846cb7d1133a50b', 'd39bc8021a23a202', 'f4c51a5cc4c6a709'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'09563ca43a5b95a5', '23cbfbccc986803d', '56092415ff18ddae', '5611da180ae98ad8', '59ae074a80c60a55', '5d27a170e6620d88', '605410526adde4cb', '64e7704f5ed11c53', '7574d1cc446266cf', 'a7706399ae118b08', 'ae2ae92dc5ddba2e', 'd709ad2840c1f7d3', 'e3a6c93814d100e6', 'e91222e2b46f45d4', 'e9cc4dcd94d50d04', 'f476979b9eb9df92', 'fade1f71db550e51'}),
            },
        },
        4: {
            'tag': 'ratios_se/4',
            'rel': {
                'w': 0.00012499218815098065,
                'cells': frozenset({'0c4e0dc89431c085', '1c533261c39d20ac', '3dffa6f2e62d1ef6', '4820e40f4394dd4f', '6103afa9279cce51', '62f705320ae2921e', '6e09e06c1b607be4', '99a02178182ab9d4', '9f5f083b2f74dcd1', '9f7561226731eae2', 'b0716a8203f84171', 'c2971bdbb37cb095', 'c91f26e88bb1da15', 'd548d440fdb52528', 'd681584444f559bb'}),
            },
            'abs': None,
            'digits': '1d55d7ff940dbcbe',
            'sign': '3c32c26c60d0bdf3',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'15562eaaec2737dc', '2553637a72f5aadd', '4ae7f7dfac0026a2', '4c7737d35e2f3b10', '4de08bebc40529a6', '6dba51352cbeb767', '7d5275909cedbd70', '8bb1e3658a559922', '9845d42f53dc5fea', '990cd40c8ef63c57', 'a56ce87355ec627a', 'c0647d54ead33919', 'e46962afbd08d816', 'e5305ba16088ad33', 'efcc1af0c9b8c08d'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'067279c2d2730e2b', '085dc0f1a6058b26', '0ecd1fa788a63226', '123d6c063422ef50', '2ff3cec7e8ba32d3', '6034db01d35ecfdf', '6aca3a39803982ca', '81e04b20790ea0da', '99623491243212e2', '9cd1c881d19b3b13', 'a3f4842fe220f39f', 'aeb850ae917cbb0d', 'b77bb26daa538a61', 'b806792e95debcf0', 'c7ca29e922354325', 'cc150f715d6ad223', 'e9ff6fa5df702183'}),
            },
        },
    },
    'period_min_sc': [
        {
            'tag': 'period_min_sc/0',
            'rel': {
                'w': 0.0012492194004319248,
                'cells': frozenset({'1736dc28a05ea4dd', '3b21954ad52bfbee', '50f1d88985f9abef', '541effafccd932f7', '58ea79c8f3d3da86', '6ba6ef794cedeb17', '76eba366be6f9eaa', '77ef0a07b9040f05', '98b1906bd2c58be5', '9bc662b52baff5ad', 'a24a277229941436', 'c67152eabc91a215', 'd16fe83bbfce81e6', 'd1d78e984fa13d3e', 'e5318b80409dc9a8'}),
            },
            'abs': {
                'w': 0.0625,
                'cells': frozenset({'0997168051c33c76', '1e364fe8ba169bd0', '1e85a209aca33da9', '3f7dc0e0c5a034c8', '462fa8965a6804ed', '4c512e841ec64ea4', '5e20b3c625f331bc', '8df7f0de3391b6e6', 'a795809acf1f4740', 'cfac74c0d5d833ab', 'd6aac86c4cc2f8d7', 'f2ff670935a744c2', 'f3d13d9550a8f343', 'f48da19f2a64e917', 'fc836560ce06bb39'}),
            },
            'digits': 'b13f8b8ce9e89a09',
            'sign': 'a53563b17a3f21f5',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'2c2f69e479c32d39', '2d46a5d6a60938c4', '3186830787d7e77c', '358e8f8db0a1a74d', '3f475dc0006bba3e', '41c4bf36ba0f1504', '6a73dac47ef14782', '725b5a1d6cf1c679', '7bf8569ed0df485d', '83112f842d19473c', '8805244fab131dc3', '92632ee3366ed6d7', 'ba30d579b8253169', 'ba4503a3670d7838', 'd312fc26458cbe66'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0edbf2308b9d7ac1', '18fc31124d0d5558', '3316d53bbc5faa39', '49018292f4e75de4', '56f7541450b3fad2', '6d2c3a27fa1f97d6', '79637816c6097010', '8b5626ef27143d43', '99401c5017b9a0e0', 'a4c1f0349aaed985', 'afc3d9a4a9b53620', 'c255e81c99048c7b', 'd13791649cf47273', 'd33d7e4463888aa4', 'd43369c303e4ae2c', 'e4ddbc2472bdbff4', 'f922fbeabbbd0fc7'}),
            },
        },
        {
            'tag': 'period_min_sc/1',
            'rel': {
                'w': 0.0012492194004319248,
                'cells': frozenset({'00f07823f326daab', '03ffbc16e18e190f', '07f3403243a9502a', '1aaa24c951f63a2b', '28a66b68429670f6', '2e6517eb9f922736', '577ce59166460c94', '62d2adc7e86c6982', '7919258c2016f7bb', '88cd1667c337d582', '89e2696b92c464b8', 'aa2fe8d1641b4db2', 'cc0ee4a424181c20', 'e0be9ccab0230829', 'ef82d6c878b7a09e'}),
            },
            'abs': {
                'w': 0.0625,
                'cells': frozenset({'09893093ee6af4a9', '0b77a4f2c3271b6b', '1417a76dafeabf30', '23d53408a83fa26d', '4340d6778b3abbe0', '59ae143438d7c43d', '6893117dbccc338c', '717992afa07c2615', '788c3e6b97aa5ca9', '92f325b923aa4551', 'c42dd438ed1c790d', 'c4721019472d460e', 'd73741dfcf360ac3', 'd7e6f5f8c243dd77', 'f7758a70a0901c0d'}),
            },
            'digits': 'f72c93d6a2ff030b',
            'sign': '6b3691adcb52e7ca',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'10951063f976f2bf', '1fb089ca31f10b2e', '236647f6bbc350a6', '245782f16355d935', '31b9ec9ab814db1f', '55c45271cab6cf78', '57bdb5f5c99910e9', '5b457335981dd229', '5d7e0e62796f067f', '6f047243240a0ac7', '9b7b99d146adfa0a', 'c0bbf508e148d1f2', 'd05bd7d51168da1b', 'd85d30a79391263f', 'fc88b94850be5c6c'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0222834e161df149', '036f16e378f8b425', '190244e3eb4ef159', '1a7bda36911aa59b', '1b6ffd60e23393ae', '24d5ced3cc987331', '723f7e8d963af776', '7374524de5964f35', '798622d871e37286', 'a5e318f0a668aaea', 'a73bba87a3a9f68e', 'bc054c81405d7cf7', 'bdabc2926c773554', 'ca7b7dddc323213e', 'e5a32e2603dd19d7', 'f879d3cd3d99d306', 'fa2fb8334c6859fd'}),
            },
        },
        {
            'tag': 'period_min_sc/2',
            'rel': {
                'w': 0.0012492194004319248,
                'cells': frozenset({'05881fda102b7613', '0c2e9c14b37b36c3', '229a5890ab22d477', '26dc03bc3bd26eb3', '3a3164c5cc5b23e1', '43a0a36ce49517c3', '43cbf502d25e7b90', '46606833e9ddc748', '6ac646881892dfc8', '6d8aaad14f6185d1', '8a1afe9c4e70fdbe', 'ad439e5c04e2d83f', 'e02fc4e3506500aa', 'ed78b8943b890b02', 'fb1cc70244c6b512'}),
            },
            'abs': {
                'w': 0.0625,
                'cells': frozenset({'1392ee0142235ed1', '181accd24fec045d', '1a47366209ce6c1d', '2dc34c0a8d88b2de', '5b6cc8f033d1a292', '5d9a1cb0c4523b4f', '6ba91c2dc4d7573f', '92203f9f9f0c495a', '9552936a4ed6b79e', '97f514dce5f24ae9', 'ad779267203d7e74', 'cbec542da1878130', 'd28001a63a1393c5', 'daf2fd765f7bb322', 'fa892d9215c5434f'}),
            },
            'digits': '6d1bb2860bdd9943',
            'sign': '3d9b4f9fe143a405',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'0ac7717fdf7ee355', '0caf72ccb0572dd9', '1d2f3dc2587b2b4e', '320a2f66bc4b52a9', '4030e92416a9fca5', '5371fa52f5005cec', '6a720aa5fc0b22e3', '7ad6bf1ce1a0d3c2', '8623dd0ef7d069db', '8845b3f7d451e19a', 'c2e6cd975ac615fd', 'c64e03fadf732e7f', 'ea579f1ab6cc3889', 'ebf402b3036b31ff', 'fbd376873eca7c25'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'1ecb0bdb26151e20', '2e0cd72da3c9907f', '3da85cc7a8b5118c', '44bb27174220b589', '499408521691c72c', '50e2234bcf7e37d7', '557acb9606d73e3e', '9a00aab3b203dab9', 'a0d2c55a04fbd149', 'a25dd074d71c328f', 'b83523af92df0283', 'b948ea9b76830c2d', 'c9b2ab9c9d8311d8', 'df2b636892bc08c9', 'ea04233a2ebdd87e', 'ed1d7ec8d37576ee', 'f0a7825991ae0d00'}),
            },
        },
        {
            'tag': 'period_min_sc/3',
            'rel': {
                'w': 0.0012492194004319248,
                'cells': frozenset({'17684a0cf203f48f', '242193804390d338', '45ea6975c3ae74fb', '55420d5bc8eedf5e', '5916dab5143860ec', '779437101b178eeb', '9efed8687efcdde6', 'ad4e99f672f34405', 'aeb80873e7a9fe71', 'b1ad0ca686054414', 'c3c6a6b69f33f610', 'd03fded611bba3bb', 'd113bcca0bc4ccac', 'd9dc61163408984d', 'ea939a353ecca23f'}),
            },
            'abs': {
                'w': 0.0625,
                'cells': frozenset({'0a75654fe8337ebe', '141190fb4a504f6d', '26205549fec11ed8', '47ec1c77521eeca4', '4a1fb7eb5f6e7020', '5461b963d493f643', '5c2d77502b027ecf', '5dbe2ac7e265d911', 'aa227d6ede6c0578', 'af01d69d6deefeb7', 'b3b020cd9ee9852e', 'c0b921e990a4b881', 'cb17e4050c73e624', 'de7847a04d428337', 'f820b3acecd59eab'}),
            },
            'digits': 'dfe847ceaffe948a',
            'sign': 'a30a69ada4a80239',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'1ef582559cda4c7a', '21d76cb5669f1765', '22f312ee21ad455a', '3c18e5c417bc92d1', '59fd6870e30651ee', '6e25741c1f57c870', '749e2bb6d2d67f88', '79a6890529bb25d1', '8cc8188b92ae6b18', '9a252018a067030a', 'a3630cb80169420d', 'a7167a2460f42143', 'b398ca464c8b4b61', 'c7e2cda1778978f6', 'fd10bfda8566a6fe'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'140217bb6e6a910d', '1d27892f69109cd0', '2286e95401cf1caf', '260a8410a5e5867e', '368c22cee5efd64f', '38ff6b06e6bb10b0', '500166983cd54bd2', '5061b779bcd29a00', '59049c1f77f2f8a1', '598637242e8f4e97', '696e308d5ce13810', '894ab9ab98826200', '8f7d0fba15b9a32c', '992a002b0f8a3256', 'a346e0678e5a0e1e', 'daf3d7578673b2c6', 'fd71b05157ab4834'}),
            },
        },
        {
            'tag': 'period_min_sc/4',
            'rel': {
                'w': 0.0012492194004319248,
                'cells': frozenset({'0fcc6f9988a4ec9b', '43dd70c991473bd5', '4616ac0553bbdc20', '52099e0fbe299e0a', '60def621f39f9134', '6cdfd5dbd60f6270', '71a7ed2719d7f687', '8217c63856eb16f1', '8d0c4fd89de379bc', 'b42685804aa453df', 'c21edb155aef0200', 'd368847213aff1fb', 'edc0f6424b1b0dce', 'f89d7cb40d434ad7', 'fa4c4f36bc95c620'}),
            },
            'abs': {
                'w': 0.0625,
                'cells': frozenset({'03c2291a0acbfb8a', '0f065fe05d13173b', '2041aca07b53c7f4', '21f121f7b5527e68', '3e2cd74849f4cfad', '4187aa092ab61540', '4e1ef7e517e2f823', '6bfe0bbd46f406ac', '738063937904cd90', '7c890947c1c49d4d', '8c2a3b0ac60483f4', 'd1b7e88af1ee9527', 'd66a29c0864017d3', 'd86ef975d276dea1', 'dd825d3c74c1779c'}),
            },
            'digits': '0d96bddf8bac879f',
            'sign': '8a88959f0e2b7c1e',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'024c53fb72cb197f', '098f1ce0bf69695b', '12dad5385ed31803', '1463e60a5657c911', '1c1912fc6bbce7bc', '284adb08e271fc5b', '4b6647848d3de1f0', '52801024cc744c6a', '58e1b66b6c27f487', '695763f3baa76e1d', '6f0f9142452b3c28', 'a323385554d8c3de', 'b7149e800e1e84ec', 'cadbd882afc7b3c1', 'fad0c3b3c9d84d13'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'06a0900eb0481a20', '138822c5b9509dc3', '2eab8443e2d6079c', '34200cef7e7fed12', '440acd2c04a349b6', '4c4ce3848fb8b985', '60d36baa11b29cb6', '61e9d38111376d7c', '649e3aa1a222a571', 'a7381a72579c172e', 'a919f19923cd9498', 'b1ab0d5275896c4d', 'c66b9b221e17dbe7', 'd28ff482af8930c5', 'ecd8b4244f3d51af', 'ede673bfc2337406', 'fd21fd420f9e09b3'}),
            },
        },
        {
            'tag': 'period_min_sc/5',
            'rel': {
                'w': 0.0012492194004319248,
                'cells': frozenset({'0c3e1f67cfeb97f2', '2a59c79065ac4518', '33e0b98fc2f04ec7', '430e28c7f232fd46', '46f9035fe3b55d77', '7b0c06e5b1cf6df0', '7fcd1c0d71aabdec', '809ceb922a2d1028', '818c79a9b461f9da', 'af682cc86ef944d3', 'c8f88e9c9d908fb5', 'cf4c58052a1bb56e', 'f53a5c0805b3c333', 'f5c83f1120e9d47d', 'f7728f9e1040591c'}),
            },
            'abs': {
                'w': 0.0625,
                'cells': frozenset({'0b91339020843cd0', '1c87d7955591af65', '1d176756e2e8fb6e', '1eb1b46c7e390aef', '23a433f08d84318a', '32dd4245ff00997d', '49715e2fc7f84cb5', '4d8e7fcd153c4911', '5c55d7e97cc3af66', '5dd88ad10720cd3e', '736066f09a505feb', 'ab5dcc142e7b278c', 'b861be5fdcbfa6cc', 'c36d369fdbd713bc', 'f36796c6d0181586'}),
            },
            'digits': 'fe541a33df84bdd0',
            'sign': 'fbe3c8a073cb4bdd',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'08927d7c945eacbf', '21abe30a39f2ab9c', '23856cf31c344c28', '2d64b2c2bea69486', '442f28f4c4874c87', '4979aeab743bb01b', '7d13a891e6f03ab2', 'a1a16eda2dea623f', 'a2fcd1f1d8d7ca9b', 'b5d96529e003e18b', 'dc1c91797de1a2b6', 'e4c795375f882980', 'ea2baa1445b167a4', 'f03889abe9bb8c29', 'fb16d1083f63cddb'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0d6085b7160a3aa7', '170f3bf00b6ea1b2', '2bda1e8a1fcb4fa9', '30e43b3e7e452aa7', '40a62d0496f57ebb', '42c1ee170f20c535', '4c45f9a55ba8f118', '5885d5616adeee76', '65d86fa3a11d1623', '79febd7cd32a2c40', '7b6ed527a0284af1', 'b2bc3e2a881fe99c', 'b694df0fe93ed7b2', 'bc6f1ef4a84cfdd4', 'cc383ccd94204c8c', 'e17ddf68cd7ed8f6', 'e6e2e52636268ba3'}),
            },
        },
        {
            'tag': 'period_min_sc/6',
            'rel': {
                'w': 0.0012492194004319248,
                'cells': frozenset({'12ee3101e5fa891d', '3f144f10f76eea4e', '3f46aaf374868c22', '4229c0504c0ff325', '455775d215e465e8', '796769a12e175869', 'a9db68c520dc3c81', 'b741973a61ce862a', 'bcee9d78e9698ac8', 'c521d6826307d7c1', 'ce9e5fb2415b9f05', 'd1dbabd3ea108235', 'd6ac9650bad1e76d', 'eeeb3735e06fa8ee', 'f8bf44813a3852b0'}),
            },
            'abs': {
                'w': 0.0625,
                'cells': frozenset({'0f100070e9d9b553', '19027c5862f7b1b8', '1b8cb4a6a48df93b', '23394b90b27a4194', '3ad875e708c196dc', '3d2e6a1290ed3174', '404348e4a9ec6215', '40a38cbce4b0ff10', '5934179f9361f2c2', '645143ff862a3f0a', '68746ceae573f309', '6e7474b60d24c0c9', '81904762ac541fb7', '89180e25616193f0', 'f05e35430b245418'}),
            },
            'digits': '191ff5163dcb6ea9',
            'sign': '6d7e8f9ba0cdfb2d',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'079f37439f450b9e', '0954faba485ffb10', '2103c74c3b983c01', '2dcdb9a890ef2796', '59c3eb2cca0d3206', '7d1d3cbd8566c9a8', '9048e2a113f9d7b7', '92d2f24d7d9749d4', '9375c732b89337b5', 'b19e21b7a4377ca5', 'c074e7ddc39c282f', 'cce39c37242d9618', 'df4d4465aa4b8c66', 'f4f1a46340510442', 'fac0da483e64d082'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0197a500fd0c57f4', '0f91d655eb7a69e3', '142edb58a55218d6', '165bb1f7a9fc482a', '2b8de06798a354fe', '2f80216c8c85e83c', '376ac0d2865fbd6e', '3c06b5ae1ddb35d1', '63dfff559bf5eee3', '73f048362dedcd52', '9f1c962b5d79bead', 'a3aa7467d183e32f', 'a592a9c096e845f6', 'd7adb597d651d0b5', 'dd0169e4651ca42d', 'e75c633727b4f458', 'f5bc6c8be05cee12'}),
            },
        },
        {
            'tag': 'period_min_sc/7',
            'rel': {
                'w': 0.0012492194004319248,
                'cells': frozenset({'1d4ae21f46df1c07', '1ee74e57ac8c51ae', '2c3fe8573f789d40', '55232677435c9a04', '69793cd128f02c98', '6b3809e3ea3e565e', '6f4f7019fb49c225', '77b6c5a3a07ccf99', '7956e791d12c11f8', '8dfd30d6ca9f685e', '99ea5bbdaaa09f04', 'a43542fc0a010e4b', 'c14769190ce22886', 'd284da541206eb7b', 'efb8ccdbe1f0c812'}),
            },
            'abs': {
                'w': 0.0625,
                'cells': frozenset({'03a97d7045154d09', '368a6c0757132b3b', '45af2fc688138612', '483a71c84c09df81', '52a7bed6adc7b92d', '54b7cbe090ac7c16', '60f99552914362aa', '61cb56307dbc1a5c', '6fd0290b479ae179', '8df534f61e9a16ce', 'ad3ef97d222219e1', 'b98b5a1da624b56c', 'ca05d1c20e2cfb49', 'dfda727aa11e0926', 'fb71a378342e7d89'}),
            },
            'digits': '677f1b390f67a902',
            'sign': '690aa3e7678e263f',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'10a21db4c5a4e117', '197ac534484401d3', '2275f39f3c3aeecf', '2aa29c2523fbe25a', '2b114fab2b3ea78b', '48b4ba0ff59125aa', '7d1816d605dda04a', '820e17e49cd963b8', '9fce4deccf388306', 'a09837d09b9e7286', 'b5b5de94f2409088', 'c19204cdaa9918fe', 'e5da843ae523009d', 'eeb842330cb9a67f', 'f986f4a729f4f7f7'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0890faf8c4585072', '42818f86c1e8fd86', '49678f16b90b6353', '55d80285610b4f31', '5f0e9fd0962a6bcc', '76919aa28cc80338', '7b5dbb2a0cb61bf5', '8863ed2a5fb15a25', '89bc5f86bcd0bebf', 'c05bdd55d2ba5791', 'c28a80fcab55bcc5', 'c33838163609e050', 'c8889ae202606eb7', 'cc17dd344858caf4', 'e6cfd4fdb019ff38', 'ed2cf046026604cc', 'fe2fcf5f360c2e8c'}),
            },
        },
        {
            'tag': 'period_min_sc/8',
            'rel': {
                'w': 0.0012492194004319248,
                'cells': frozenset({'0d99f130b5386b83', '1418e0b86ca68b80', '1a32027bbd9a3fd2', '26b73e1050277e65', '35b1d4d6a037f3e1', '3883e905bdcdc6a6', '4e1ec54bd18a97c1', '91388b63c6147a45', '9b0260428c621d09', 'a10650719b83c0c9', 'ad0ff4a681b499f6', 'b3d069220e18874e', 'b57e88d3240f3da2', 'cbaee3db10b07c08', 'f691f5b0d97e965f'}),
            },
            'abs': {
                'w': 0.0625,
                'cells': frozenset({'0330dec37a6bf506', '073404d81b920009', '0ae4673742ff840c', '1c04c394a6c774dd', '2dcee3a926d1a927', '5a7250801dcf2578', '5d49940f01edeb3e', '5da05459088d5554', '7159ad7929121598', '79386eb57bcea26c', '8c9667b16e9a1251', '9db1adc16a248cbf', 'ce71c0011c8ccd02', 'e16ffbc518e325bc', 'ec3db1a0fff3d2b1'}),
            },
            'digits': 'ac3fb77653493a60',
            'sign': 'be031d541a3eb719',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'2ea5f2567103d90f', '33683e9b36127825', '4b90e83c3960a8f0', '547e8c20c7fbfcc8', '5c7045562e12f7aa', '6790c91afbcf18b2', '6d5b4cfb42235d64', '859f0407b5d4c33a', 'a057520597077918', 'be99a1106780421f', 'c022478d40e8359a', 'e3912c38dad0bb97', 'e9a6c96267d34b2f', 'ee2586832feae328', 'f22e855b6446081b'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'1930e592c234e5f1', '25ebda9597c9dea4', '41619fb74ab5954b', '4560997ce8c273e7', '51fdb8497b53892a', '54a5a0114a866377', '5aee214791a823e2', '68f8ff269ca78368', '81dc18d99e81e540', '98d5c190be058809', '9e9e60d2e0b3c273', 'af187fb53f7b72c8', 'd5ebebf91e00b74f', 'e1cb3c0997ea6919', 'e4d838b67c22c29d', 'eed1118a3d67640b', 'fbbb9ca641e6b668'}),
            },
        },
    ],
    'xi_stop_se': {
        'tag': 'xi_stop_se',
        'rel': None,
        'abs': {
            'w': 0.00125,
            'cells': frozenset({'21c8002d68ebfa14', '21da8bf0d2f03acc', '22705553d7895baa', '38ca7009978ae66a', '3ceb4232030ca196', '49b0c8bd79fda62d', '5124f7c7b7367bcb', '60945c711ef406c0', '72fb852de18b85b8', '73db667202a2953c', '87e9ed7890a41a01', '94a405ce7bfb9f28', 'b784b74bb4661fbf', 'd92e11e973e2a989', 'e5b4078001f00c47'}),
        },
        'digits': '3ab8e02b83720758',
        'sign': '1ad2177fa4a29e63',
        'inverse': {
            'w': 0.002496880198587199,
            'cells': frozenset({'08429c2eaf247f6d', '1608a4afe870926a', '3f4127c1b96cb8d7', '40b38924201286a3', '484891ed794d6433', '4c09eafa3de342a1', '52297dcaa2cad6a9', '54bed825983a6810', '568b5abbd81136ef', '5a1385f15dbd406f', '8cd9867ced24a64d', '94a3586aba785837', 'a17345b64be088a1', 'c72e8fc7a6926af2', 'cd78193d453fea68'}),
        },
        'n_digits': 2,
        'near': {
            'w': 0.28782313662425574,
            'cells': frozenset({'00fb0f4d39350dc9', '21423d39bba27a26', '24bc1268bbc59f56', '27b15afb77f360f1', '47b31c7a875b95a1', '66e3bcf02a90bb51', '7ac184c013caa4d8', '88fd443fcba95b2b', '8aafc96a90ac3784', '9ba287a50789890d', 'a807ace0b8d0669a', 'aba8f5e65760060c', 'c54b399a144f6531', 'db157d004dd19525', 'e6d3569b21910267', 'e9f38f497a5310c6', 'fac112c07bc92539'}),
        },
    },
    'xmax_ratio': {
        'tag': 'xmax_ratio',
        'rel': {
            'w': 0.002496880198587199,
            'cells': frozenset({'11808817ce32c28d', '1b0e4f5e6d2ca513', '42d85d79a844f00a', '471b17c5b0908355', '4c12298411c37013', '90583318db2213b9', '9cd2c9293d2acd63', 'a1b517fceb57f453', 'a8897199c08c4926', 'afd402dcb0119a60', 'bd99b5104a62ac4d', 'c9719033c0290275', 'ceac59c3e1cff230', 'd34a696ac930df7c', 'fd566df3bd445325'}),
        },
        'abs': None,
        'digits': '78cfa060dd9f0958',
        'sign': 'a817677fb1562091',
        'inverse': {
            'w': 0.004987541511039074,
            'cells': frozenset({'08c56c65f01301fc', '17979720dc188179', '275910a479e2a0f9', '44e6f2e4b831fd0d', '5c6e3d86c0e27277', '5caf56911475c0e7', '5f701761f9e8103d', '74b6df66afc7dab1', '7d87ddcf730034cd', '943c11795ad7b980', '99afafbb17d2335b', 'a5d315fdd7c1b63b', 'a8f3e95968ecc394', 'bbd2367090aa5a1c', 'c58e6da13614c8bc'}),
        },
        'n_digits': 2,
        'near': {
            'w': 0.28782313662425574,
            'cells': frozenset({'07a5d8815faefe36', '0811d580848b0533', '1f01cf73deb68864', '2f62a54f2336368b', '8dca0e73602551c8', 'a3dbc823bfe8407a', 'ae404e37d68f4c4f', 'ae565205ab8d07ba', 'ba328c575c167f28', 'bd1d90163a499931', 'd40133f51c9fd23b', 'd6e19008d72cb763', 'dfe31e0222b796d7', 'e14df473b00542af', 'e67e2d2f405ff370', 'ef1be49098e2d77d', 'f53db16cf4d4a022'}),
        },
    },
    'rates': {
        0.3: {
            'tag': 'rates/0.3',
            'rel': {
                'w': 0.00012499218815098065,
                'cells': frozenset({'00209dd29edce650', '0bfcb50712cbe0cc', '2605087fc1d34d3a', '3b1368c23ee455b1', '3f5fd3171eda4467', '3fa9fde6fd3c0c7d', '6494c051ed7ce177', '6d48b13f67205578', '704ae553bfd1caf6', '79ff202a64a635e5', '91d34b220c103640', 'cf99ba9e3e6d43c1', 'd939630b3c008472', 'e0824659009d3de9', 'fc6ff7dad61ef919'}),
            },
            'abs': None,
            'digits': '001fa9fab33032aa',
            'sign': '778fb6a4c9fe1563',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'0ea1a4e35f890315', '1cadcc08e9cbdcae', '1efe798c0eae60c6', '2f3d4bc43bc8c1e7', '4c63368734e7117f', '5ecca2d14084e04e', '60e119c0410018e9', '649877ed0b49dbd0', '84d054a4c5c968c1', '87f73ab99b256bfc', 'a3a15d00663976cc', 'a59675c11b1895cc', 'ae597a544dc4e53b', 'ce30cd2526440405', 'db4e9d866e2b9408'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'0743c34295f59111', '0c73ea36ae8acfa1', '14e9628c24da79c4', '17b302ebee34d843', '212a6a8e1b301fcc', '2aeab04896b8131e', '4497e9462450d683', '46264a3aa9cd39f6', '51d3c30786805870', '5400b9f0017a4682', '6e0966d72ad5c236', '6fbeca2efc7601a4', 'a0001a87b7baa9e6', 'ad3038ae1673b85e', 'c18bb4a31b7dd97b', 'd62ba23d5973e3fb', 'ef5ea5db99db255c'}),
            },
        },
        0.6: {
            'tag': 'rates/0.6',
            'rel': {
                'w': 0.00012499218815098065,
                'cells': frozenset({'1bee65955268ba3b', '37ca0b8e70ebe876', '4ee486907fe7aa10', '8e1d3fd3c48d2775', '8e8a8c8c1131e89e', '8e9316bdc706228f', '96a61b572f3b0562', 'b41d4fc42732b3b4', 'b45bd958b59a8748', 'bc72672bbca03b0c', 'cac7d20dcd7b4753', 'd629bd77493efa33', 'e3010c71bd86a1f5', 'edbad288046205fb', 'f89c437f4826091d'}),
            },
            'abs': None,
            'digits': '65243af2188b651f',
            'sign': 'd680e27cec8c0322',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'06dd2e5d9b3920dd', '159721f5a31cc1c6', '23daad3731aa67fb', '2bd47dc8514843b5', '351b849d3244af64', '4a2c693174db2c1c', '4d8ce5dd97cb200d', '5ccb03a2a481f9c8', '6387231f8b9b20ae', '90b269eb8f02e212', '9d14a81f78cea030', 'b801e1d54c396b34', 'df3b2a330e990546', 'f713a772c24a09a5', 'f80eeca4973a7638'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'124d40d6bac41e25', '2a3e95dcd4f32749', '370af209663cbded', '5edb354368a52892', '635dbfad49cb9982', '70f234092f4deaa1', '77caccd3c8652fbf', '939f07b288afc18f', 'a12ffa7f10f7e191', 'a80046adb0466d95', 'ae76c0628a1ff474', 'b3035f1691cbab86', 'c29644c6461dd82d', 'e90be9fc83417e61', 'f31b3522798b81ca', 'f431ec07e6825908', 'fcf4945e7694a3bc'}),
            },
        },
        1.2: {
            'tag': 'rates/1.2',
            'rel': {
                'w': 0.00012499218815098065,
                'cells': frozenset({'2645bb555738a91b', '3a34dc00ce23875f', '408d6ca06919f8bf', '5269ac8a4b42f666', '679eaba15619719a', '6a8d6513627a2930', '88f85dcda3c0aacd', '93d8f8f250a801c7', 'b6a27d27ec1088b3', 'b997e31f8df7e5a4', 'bd000032a7c1b081', 'd7978dbc7215230e', 'faf708c729b0ac3d', 'fe13b2ed182dcd19', 'feaae2c64601029d'}),
            },
            'abs': None,
            'digits': '2e89d282572b36b6',
            'sign': '212ce4557c37eec4',
            'inverse': {
                'w': 0.002496880198587199,
                'cells': frozenset({'0654f52e8994273e', '13e0fa0260134a5f', '18e04c407b567530', '3f9e7929a6132d1c', '4629ed557b67a93b', '5a8be6fd8e52aaf0', '5c1b9fcc90abc03d', '6cfc2c90811db8af', '7181b1bc39c78c28', '9ddd8365a8b162a7', 'a7617cb1d0bf3dc0', 'd3c95cc6e0ca3314', 'd5ca55680b63fc83', 'e379958b95cda0e7', 'e5e05602debff28d'}),
            },
            'n_digits': 2,
            'near': {
                'w': 0.28782313662425574,
                'cells': frozenset({'142f3c0392d15b89', '14bca21cad01f363', '1881022796064c9e', '192fa953cf0b9ed1', '1fa280a31da8110a', '39234a620fa44bc1', '3f75b402bdfc85c9', '6567a7aaf1ff30a9', 'b401c02652e340bc', 'bb8a445117bfec8b', 'c830dd9c4222cffc', 'd169471255313fbf', 'd533dc6e14c464bf', 'd7af261f0e4ebd23', 'de074831c8e5878a', 'e136d61e2a707d07', 'e2c0ad228b26a4dc'}),
            },
        },
    },
    'any_run_fails': '5ba0be2573d32712',
}
